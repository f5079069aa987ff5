//! `deformnet sample`, `voxelize` and `normalize`: the geometry tools.

use std::path::{Path, PathBuf};

use clap::ValueEnum;
use deformnet::geometry::{self, Normalization, NormalizationKind, PointCloud, TriMesh};
use deformnet::{Error, Result, io};

use super::GlobalArgs;
use super::file_tree::for_each_input;

const MESH_EXTENSIONS: &[&str] = &["obj", "ply"];

#[derive(Debug, clap::Args)]
pub struct SampleArgs {
    /// A mesh (.obj, .ply) or a folder of meshes (searched recursively).
    pub mesh: PathBuf,
    /// Number of surface samples per mesh.
    #[arg(long, default_value_t = 16384)]
    pub points: usize,
    /// Output file (.ply or .npy), or a folder when MESH is a folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Random seed; the same seed gives the same samples.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also write per-point normals (PLY only).
    #[arg(long)]
    pub normals: bool,
}

pub fn sample(_g: &GlobalArgs, a: SampleArgs) -> Result<()> {
    for_each_input(&a.mesh, &a.out, MESH_EXTENSIONS, "ply", "sampling", |input, out| {
        let mesh = io::read_mesh(input)?;
        let normals = if a.normals { geometry::SurfaceNormals::Compute } else { geometry::SurfaceNormals::Omit };
        let cloud = geometry::sample_surface(&mesh, a.points, a.seed, normals).map_err(|e| e.in_file(input))?;
        io::write_points(out, &cloud)
    })
}

#[derive(Debug, clap::Args)]
pub struct VoxelizeArgs {
    /// A mesh (.obj, .ply) or a folder of meshes (searched recursively).
    pub mesh: PathBuf,
    /// Grid resolution per axis.
    #[arg(long, default_value_t = 32)]
    pub res: usize,
    /// Output .binvox file, or a folder when MESH is a folder.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn voxelize(_g: &GlobalArgs, a: VoxelizeArgs) -> Result<()> {
    if a.res == 0 || a.res > 1024 {
        return Err(Error::InvalidArgument(format!("--res must be in 1..=1024, got {}", a.res)));
    }
    for_each_input(&a.mesh, &a.out, MESH_EXTENSIONS, "binvox", "voxelizing", |input, out| {
        let mesh = io::read_mesh(input)?;
        let grid = geometry::voxelize(&mesh, a.res).map_err(|e| e.in_file(input))?;
        io::write_binvox(out, &grid)
    })
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum KindArg {
    /// Bounding box centred at the origin with diagonal 1 (ShapeNetCore v1).
    UnitDiagonal,
    /// Bounding box centred at the origin, largest side 1.
    UnitCube,
    /// Lowest point on y = 0, minimal bounding hemisphere of radius 3.2 (PSGN-style evaluation).
    Hemisphere,
}

impl From<KindArg> for NormalizationKind {
    fn from(k: KindArg) -> Self {
        match k {
            KindArg::UnitDiagonal => NormalizationKind::UnitDiagonal,
            KindArg::UnitCube => NormalizationKind::UnitCube,
            KindArg::Hemisphere => NormalizationKind::Hemisphere,
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct NormalizeArgs {
    /// A mesh (.obj, .ply with faces), a point cloud (.npy, .ply without faces), or a folder of meshes.
    pub input: PathBuf,
    /// Which normalization.
    #[arg(long, value_enum, default_value_t = KindArg::UnitDiagonal)]
    pub kind: KindArg,
    /// Output file (same kind of geometry; format from the extension), or a folder.
    #[arg(long)]
    pub out: PathBuf,
}

enum Shape {
    Mesh(TriMesh),
    Points(PointCloud),
}

fn read_shape(path: &Path) -> Result<Shape> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "npy" => io::read_points(path).map(Shape::Points),
        // A PLY may hold a mesh or only points.
        "ply" => io::read_ply_mesh(path).map(Shape::Mesh).or_else(|_| io::read_ply_points(path).map(Shape::Points)),
        _ => io::read_mesh(path).map(Shape::Mesh),
    }
}

pub fn normalize(_g: &GlobalArgs, a: NormalizeArgs) -> Result<()> {
    let kind: NormalizationKind = a.kind.into();
    let out_ext = a.out.extension().and_then(|e| e.to_str()).unwrap_or("obj").to_string();
    let single = !a.input.is_dir();
    for_each_input(&a.input, &a.out, MESH_EXTENSIONS, &out_ext, "normalizing", |input, out| {
        let (norm, written) = match read_shape(input)? {
            Shape::Mesh(m) => {
                let n = Normalization::fit(kind, m.vertices()).map_err(|e| e.in_file(input))?;
                let m = n.apply_mesh(&m).map_err(|e| e.in_file(input))?;
                write_mesh(out, &m)?;
                (n, "mesh")
            }
            Shape::Points(p) => {
                let n = Normalization::fit(kind, p.points()).map_err(|e| e.in_file(input))?;
                io::write_points(out, &n.apply_points(&p).map_err(|e| e.in_file(input))?)?;
                (n, "points")
            }
        };
        if single {
            let json = serde_json::json!({
                "input": input, "output": out, "geometry": written,
                "kind": format!("{kind:?}"), "scale": norm.scale, "offset": norm.offset,
            });
            println!("{json}");
        }
        Ok(())
    })
}

fn write_mesh(out: &Path, m: &TriMesh) -> Result<()> {
    match out.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("ply") => io::write_ply_mesh(out, m, io::PlyFormat::BinaryLittleEndian),
        Some("obj") => io::write_obj(out, m),
        _ => Err(Error::InvalidArgument(format!("{}: mesh output must be .obj or .ply", out.display()))),
    }
}
