//! Bringing your own meshes: lay them out as ShapeNetCore v1 (`<root>/<synset>/<id>/model.obj`)
//! with 3D-R2N2-style renderings beside them (datasets/LAYOUT.md), scan them with the library's
//! loaders, and compute what training reads: surface samples, a voxel grid and the cache. A mesh
//! that does not parse is reported with its file and the problem, not fatal.
//!
//! ```text
//! cargo run --example custom_dataset [-- OUT_DIR]
//! ```
//!
//! The meshes here are built from `geometry::primitives`; yours would come from any OBJ file.
//! Default OUT_DIR: `deformnet-custom-dataset` in the temporary folder. Afterwards the
//! command line takes the same folders: `deformnet prepare --shapenet OUT_DIR/ShapeNetCore.v1
//! --renderings OUT_DIR/ShapeNetRendering --cache CACHE`.

use std::io::Cursor;
use std::path::Path;

use deformnet::data::cache::{ExistingFiles, PrepareConfig, ShapeCache, prepare_cache};
use deformnet::data::layout::{RENDERING_METADATA_TXT, RENDERINGS_TXT};
use deformnet::data::synth::sample_views;
use deformnet::data::{Category, DatasetRoots, IndexOptions, ShapeIndex, ShapeKey, ShapeNetVersion};
use deformnet::geometry::primitives::{cuboid, frustum};
use deformnet::geometry::{Normalization, PointCloud, SurfaceNormals, TriMesh, sample_surface, voxelize};
use deformnet::render::{Camera, R2N2_IMAGE_SIZE, render_mesh};
use deformnet::{Error, Result};

/// A four-legged chair with a back (seat facing +X, up +Y: the ShapeNetCore v1 frame).
fn chair() -> Result<TriMesh> {
    let mut mesh = cuboid([0.0, 0.45, 0.0], [0.25, 0.03, 0.25])?;
    mesh.append(&cuboid([-0.23, 0.75, 0.0], [0.02, 0.28, 0.25])?);
    for (x, z) in [(-0.22, -0.22), (-0.22, 0.22), (0.22, -0.22), (0.22, 0.22)] {
        mesh.append(&cuboid([x, 0.21, z], [0.025, 0.21, 0.025])?);
    }
    Ok(mesh)
}

/// A car: a body, a cabin and four wheels (front +X).
fn car() -> Result<TriMesh> {
    let mut mesh = cuboid([0.0, 0.35, 0.0], [1.0, 0.2, 0.42])?;
    mesh.append(&cuboid([-0.1, 0.7, 0.0], [0.5, 0.15, 0.38])?);
    for (x, z) in [(-0.65, -0.45), (-0.65, 0.45), (0.65, -0.45), (0.65, 0.45)] {
        let axis = if z < 0.0 { -0.1 } else { 0.1 };
        mesh.append(&frustum([x, 0.2, z], [x, 0.2, z + axis], 0.2, 0.2, 24)?);
    }
    Ok(mesh)
}

/// Writes `mesh`, scaled like ShapeNetCore v1 (bounding box centred, diagonal 1), as `key`'s
/// model.obj, and `views` renderings of it in the ShapeNetRendering layout.
fn write_shape(roots: &DatasetRoots, key: &ShapeKey, mesh: &TriMesh, views: usize) -> Result<()> {
    let mesh = Normalization::unit_diagonal(mesh.vertices())?.apply_mesh(mesh)?;
    let obj = roots.mesh_path(key).expect("the roots have a ShapeNetCore folder");
    deformnet::io::write_obj(&obj, &mesh)?;
    let dir = roots.rendering_dir(key).expect("the roots have a ShapeNetRendering folder");
    let (mut names, mut metadata) = (String::new(), String::new());
    for (i, view) in sample_views(key.stable_hash(), views).iter().enumerate() {
        let name = format!("{i:02}.png");
        let image = render_mesh(&mesh, &Camera::from_view(view, R2N2_IMAGE_SIZE, R2N2_IMAGE_SIZE)?, [150, 110, 70]);
        let mut png = Cursor::new(Vec::new());
        let path = dir.join(&name);
        image.write_to(&mut png, image::ImageFormat::Png).map_err(|e| Error::format(&path, e.to_string()))?;
        deformnet::io::write_atomic_bytes(&path, png.get_ref())?;
        names += &format!("{name}\n");
        metadata += &format!("{}\n", view.to_r2n2_metadata_line()?);
    }
    deformnet::io::write_atomic_bytes(dir.join(RENDERINGS_TXT), names.as_bytes())?;
    deformnet::io::write_atomic_bytes(dir.join(RENDERING_METADATA_TXT), metadata.as_bytes())
}

fn main() -> Result<()> {
    let out = std::env::args().nth(1).map_or_else(|| std::env::temp_dir().join("deformnet-custom-dataset"), Into::into);
    let roots = DatasetRoots {
        shapenet: Some(out.join("ShapeNetCore.v1")),
        shapenet_version: ShapeNetVersion::V1,
        renderings: Some(out.join("ShapeNetRendering")),
        voxels: None,
    };
    // Any folder name is an id; the category is the synset folder above it.
    write_shape(&roots, &ShapeKey::new(Category::Chair, "my-chair"), &chair()?, 3)?;
    write_shape(&roots, &ShapeKey::new(Category::Car, "my-car"), &car()?, 3)?;
    let broken = roots.mesh_path(&ShapeKey::new(Category::Chair, "broken-chair")).expect("a ShapeNetCore folder");
    std::fs::create_dir_all(broken.parent().expect("a shape folder")).map_err(|e| Error::io(&broken, e))?;
    deformnet::io::write_atomic_bytes(&broken, b"v 0 0 0\nf 1 2 3\n")?;

    let options = IndexOptions { categories: vec![Category::Chair, Category::Car], ..IndexOptions::default() };
    let index = ShapeIndex::scan(&roots, &options, &deformnet::progress::NoProgress)?;
    for record in index.records() {
        let views = record.renderings.as_ref().map_or(0, |r| r.len());
        let mesh = match record.read_mesh() {
            Ok(mesh) => mesh,
            Err(e) => {
                println!("{}: not read: {e}", record.key);
                continue;
            }
        };
        let samples = sample_surface(&mesh, 2048, 0, SurfaceNormals::Omit)?;
        let grid = voxelize(&mesh, 32)?;
        let ply = record.mesh.as_deref().and_then(Path::parent).expect("a mesh file").join("samples.ply");
        deformnet::io::write_points(&ply, &PointCloud::new(samples.points().to_vec())?)?;
        println!(
            "{}: {} faces, {views} views, area {:.3}; {} surface samples in {}; {} of 32^3 voxels occupied",
            record.key,
            mesh.triangles().len(),
            mesh.surface_area(),
            samples.len(),
            ply.display(),
            grid.occupied_count()
        );
    }

    // What `deformnet prepare` computes for training and evaluation, shape by shape.
    let cache = ShapeCache::create(out.join("cache"), &PrepareConfig::default(), ExistingFiles::Rebuild)?;
    let summary = prepare_cache(&index, &cache, ExistingFiles::Rebuild, &deformnet::progress::NoProgress)?;
    println!(
        "cache {}: {} shapes prepared, {} skipped (the broken mesh)",
        cache.dir().display(),
        summary.prepared,
        summary.skipped.len()
    );
    Ok(())
}
