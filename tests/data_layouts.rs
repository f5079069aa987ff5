//! The dataset loaders on tiny trees written here in every layout (ShapeNetCore v1 and v2,
//! ShapeNetRendering, ShapeNetVox32), the preprocessing cache, batches, and the synthetic
//! writer. Expected values come from the fixtures' construction (box extents, hand-made
//! binvox cells, pixel colours), not from the code under test.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use burn::prelude::*;
use deformnet::data::batch::{
    DatasetConfig, LoaderConfig, RandomSameCategory, ShapeViewDataset, ShapeViewLoader, TemplatePool,
};
use deformnet::data::cache::{ExistingFiles, PrepareConfig, SampleSet, ShapeCache, VoxelSource, prepare_cache};
use deformnet::data::synth::{SynthConfig, write_synthetic};
use deformnet::data::{Category, DatasetRoots, IndexOptions, ShapeIndex, ShapeKey, ShapeNetVersion, Split, Subset};
use deformnet::progress::Progress;

// ---------- fixture writers ----------

#[derive(Default)]
struct Warnings(Mutex<Vec<String>>);

impl Progress for Warnings {
    fn warn(&self, message: &str) {
        self.0.lock().unwrap().push(message.to_string());
    }
}

impl Warnings {
    fn any(&self, needles: &[&str]) -> bool {
        self.0.lock().unwrap().iter().any(|w| needles.iter().all(|n| w.contains(n)))
    }
}

fn put(path: &Path, bytes: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, bytes).unwrap();
}

/// Faces of the box in [`box_obj`], 1-based; vertex `i` has its x, y, z bits (1, 2, 4)
/// of `i - 1` set on the + side. Every normal points outwards.
#[rustfmt::skip]
const BOX_FACES: [[u32; 3]; 12] = [
    [1, 5, 7], [1, 7, 3], // -x
    [2, 4, 8], [2, 8, 6], // +x
    [1, 2, 6], [1, 6, 5], // -y
    [3, 7, 8], [3, 8, 4], // +y
    [1, 3, 4], [1, 4, 2], // -z
    [5, 6, 8], [5, 8, 7], // +z
];

/// An axis-aligned box centred at the origin with half extents `h`, as OBJ text (12 triangles,
/// outward winding).
fn box_obj(h: [f32; 3]) -> String {
    let mut s = String::from("# box\n");
    for i in 0..8 {
        let sx = if i & 1 == 0 { -h[0] } else { h[0] };
        let sy = if i & 2 == 0 { -h[1] } else { h[1] };
        let sz = if i & 4 == 0 { -h[2] } else { h[2] };
        s.push_str(&format!("v {sx} {sy} {sz}\n"));
    }
    for f in BOX_FACES {
        s.push_str(&format!("f {} {} {}\n", f[0], f[1], f[2]));
    }
    s
}

/// binvox bytes: header, then (value, count) runs over x slowest, z, y fastest (the
/// format's own order).
fn binvox(dim: usize, translate: [f32; 3], scale: f32, occupied: impl Fn(usize, usize, usize) -> bool) -> Vec<u8> {
    let mut out = format!(
        "#binvox 1\ndim {dim} {dim} {dim}\ntranslate {} {} {}\nscale {scale}\ndata\n",
        translate[0], translate[1], translate[2]
    )
    .into_bytes();
    let mut values = Vec::with_capacity(dim * dim * dim);
    for x in 0..dim {
        for z in 0..dim {
            for y in 0..dim {
                values.push(occupied(x, y, z) as u8);
            }
        }
    }
    let mut i = 0;
    while i < values.len() {
        let v = values[i];
        let mut n = 1;
        while i + n < values.len() && values[i + n] == v && n < 255 {
            n += 1;
        }
        out.push(v);
        out.push(n as u8);
        i += n;
    }
    out
}

const RED: [u8; 3] = [255, 0, 0];

/// A transparent `size` square with an opaque red block in the middle.
fn png(size: u32) -> Vec<u8> {
    let img = image::RgbaImage::from_fn(size, size, |x, y| {
        let inside = |v: u32| v >= size / 4 && v < 3 * size / 4;
        if inside(x) && inside(y) { image::Rgba([RED[0], RED[1], RED[2], 255]) } else { image::Rgba([0, 0, 0, 0]) }
    });
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
    bytes.into_inner()
}

const CHAIR: &str = "03001627";
const CAR: &str = "02958343";
const BENCH: &str = "02828884";
const SOFA: &str = "04256520";

/// Half extents of each fixture shape.
fn half(id: &str) -> [f32; 3] {
    match id {
        "chair_a" => [0.3, 0.3, 0.3],
        "chair_b" => [0.3, 0.15, 0.075],
        "chair_c" => [0.2, 0.3, 0.25],
        "chair_d" => [0.25, 0.2, 0.3],
        "chair_e" => [0.3, 0.25, 0.2],
        "car_a" => [0.4, 0.1, 0.2],
        "car_b" => [0.35, 0.12, 0.18],
        _ => [0.3, 0.2, 0.1],
    }
}

fn meta_line(az: f32) -> String {
    format!("{az} 25.5 0 0.8 25\n")
}

struct Tree {
    _dir: tempfile::TempDir,
    root: PathBuf,
}

impl Tree {
    fn roots(&self) -> DatasetRoots {
        DatasetRoots {
            shapenet: Some(self.root.join("ShapeNetCore.v1")),
            shapenet_version: ShapeNetVersion::V1,
            renderings: Some(self.root.join("ShapeNetRendering")),
            voxels: Some(self.root.join("ShapeNetVox32")),
        }
    }
}

/// chair: a..e (b has a binvox in the wrong axes, c no renderings.txt, d a short metadata
/// line, e a view that is not an image); car: a, b (a 100 x 100 view), c (its only view is
/// not an image); bench: one broken OBJ; sofa: an empty folder; airplane: no folder.
fn write_tree() -> Tree {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let v1 = root.join("ShapeNetCore.v1");
    let rend = root.join("ShapeNetRendering");
    let vox = root.join("ShapeNetVox32");
    let shapes = [
        (CHAIR, "chair_a"),
        (CHAIR, "chair_b"),
        (CHAIR, "chair_c"),
        (CHAIR, "chair_d"),
        (CHAIR, "chair_e"),
        (CAR, "car_a"),
        (CAR, "car_b"),
        (CAR, "car_c"),
    ];
    for (synset, id) in shapes {
        put(&v1.join(synset).join(id).join("model.obj"), box_obj(half(id)).as_bytes());
        let r = rend.join(synset).join(id).join("rendering");
        let views = if id == "car_c" { 1 } else { 2 };
        let names: String = (0..views).map(|i| format!("{i:02}.png\n")).collect();
        let meta: String = (0..views).map(|i| meta_line(30.0 * i as f32)).collect();
        if id != "chair_c" {
            put(&r.join("renderings.txt"), names.as_bytes());
        }
        let meta = if id == "chair_d" { format!("{}10 25 0.8 25\n", meta_line(0.0)) } else { meta };
        put(&r.join("rendering_metadata.txt"), meta.as_bytes());
        for i in 0..views {
            let bytes = match (id, i) {
                ("chair_e", 1) | ("car_c", 0) => b"this is not a png".to_vec(),
                ("car_b", 0) => png(100),
                _ => png(137),
            };
            put(&r.join(format!("{i:02}.png")), &bytes);
        }
    }
    // chair_a: the solid cube filling its bounding cube; chair_b: the slab |y| <= 0.15,
    // |z| <= 0.075 of its box but with y and z swapped, so it does not fit the mesh.
    put(&vox.join(CHAIR).join("chair_a").join("model.binvox"), &binvox(32, [-0.3; 3], 0.6, |_, _, _| true));
    put(
        &vox.join(CHAIR).join("chair_b").join("model.binvox"),
        &binvox(32, [-0.3; 3], 0.6, |_, y, z| (12..20).contains(&y) && (8..24).contains(&z)),
    );
    put(&v1.join(BENCH).join("broken").join("model.obj"), b"v 0 0 0\nv 1 0 0\nf 1 2 9\n");
    std::fs::create_dir_all(v1.join(SOFA)).unwrap();
    Tree { _dir: dir, root }
}

fn key(c: Category, id: &str) -> ShapeKey {
    ShapeKey::new(c, id)
}

// ---------- layouts ----------

#[test]
fn scan_reads_every_layout_and_reports_bad_input() {
    let tree = write_tree();
    let warnings = Warnings::default();
    let index = ShapeIndex::scan(&tree.roots(), &IndexOptions::default(), &warnings).unwrap();
    let ids: Vec<String> = index.records().iter().map(|r| r.key.id.clone()).collect();
    // Sorted by category (airplane, bench, car, chair, sofa) then id.
    assert_eq!(ids, ["broken", "car_a", "car_b", "car_c", "chair_a", "chair_b", "chair_c", "chair_d", "chair_e"]);
    let a = index.get(&key(Category::Chair, "chair_a")).unwrap();
    assert!(a.mesh.as_ref().unwrap().ends_with("03001627/chair_a/model.obj"));
    assert!(a.voxels.as_ref().unwrap().ends_with("03001627/chair_a/model.binvox"));
    let set = a.renderings.as_ref().unwrap();
    assert_eq!(set.files(), ["00.png", "01.png"]);
    assert_eq!(set.views()[1].azimuth_deg, 30.0);
    assert_eq!(set.views()[1].elevation_deg, 25.5);
    assert!((set.views()[1].distance - 0.8 * 1.75).abs() < 1e-6);

    // Optional parts that are broken are kept out with the reason.
    let c = index.get(&key(Category::Chair, "chair_c")).unwrap();
    assert!(c.renderings.is_none() && c.problems.iter().any(|p| p.contains("renderings.txt")), "{:?}", c.problems);
    let d = index.get(&key(Category::Chair, "chair_d")).unwrap();
    assert!(
        d.problems.iter().any(|p| p.contains("chair_d/rendering/rendering_metadata.txt") && p.contains("line 2")),
        "{:?}",
        d.problems
    );

    // The empty sofa folder and the missing airplane folder are reported, not fatal.
    let skipped: Vec<String> = index.skipped().iter().map(|s| s.to_string()).collect();
    assert!(skipped.iter().any(|s| s.contains("sofa") && s.contains("is empty")), "{skipped:?}");
    assert!(skipped.iter().any(|s| s.contains("airplane") && s.contains("no folder")), "{skipped:?}");
    assert!(warnings.any(&["sofa", "empty"]));

    // Requiring renderings skips the shapes whose text files are bad.
    let options = IndexOptions { require_renderings: true, ..IndexOptions::default() };
    let index = ShapeIndex::scan(&tree.roots(), &options, &Warnings::default()).unwrap();
    assert!(index.get(&key(Category::Chair, "chair_c")).is_none());
    let reasons: Vec<String> = index.skipped().iter().map(|s| s.to_string()).collect();
    assert!(reasons.iter().any(|r| r.contains("chair_c") && r.contains("renderings.txt")), "{reasons:?}");
    assert!(reasons.iter().any(|r| r.contains("chair_d") && r.contains("line 2")), "{reasons:?}");

    // Only the first view with max_views = 1.
    let options = IndexOptions { max_views: Some(1), ..IndexOptions::default() };
    let index = ShapeIndex::scan(&tree.roots(), &options, &Warnings::default()).unwrap();
    assert_eq!(index.get(&key(Category::Car, "car_a")).unwrap().renderings.as_ref().unwrap().len(), 1);

    // Categories by name or synset.
    let options = IndexOptions { categories: vec!["02958343".parse().unwrap()], ..IndexOptions::default() };
    let index = ShapeIndex::scan(&tree.roots(), &options, &Warnings::default()).unwrap();
    assert_eq!(index.len(), 3);
    assert!(ShapeIndex::scan(&DatasetRoots::default(), &IndexOptions::default(), &Warnings::default()).is_err());
}

#[test]
fn binvox_fixture_reads_in_ix_iy_iz_order() {
    let tree = write_tree();
    let index = ShapeIndex::scan(&tree.roots(), &IndexOptions::default(), &Warnings::default()).unwrap();
    let b = index.get(&key(Category::Chair, "chair_b")).unwrap();
    let grid = b.read_voxels().unwrap().unwrap();
    assert_eq!(grid.dims(), [32, 32, 32]);
    assert_eq!(grid.translate, [-0.3; 3]);
    assert!((grid.scale - 0.6).abs() < 1e-6);
    for (x, y, z) in [(0, 12, 8), (31, 19, 23), (5, 15, 10)] {
        assert!(grid.get(x, y, z), "({x},{y},{z})");
    }
    for (x, y, z) in [(0, 11, 8), (0, 12, 24), (0, 8, 12)] {
        assert!(!grid.get(x, y, z), "({x},{y},{z})");
    }
    assert_eq!(grid.occupied_count(), 32 * 8 * 16);
}

#[test]
fn v2_meshes_are_rotated_into_the_v1_frame() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ShapeNetCore.v2");
    // Long along z (v2's front axis is -Z), thin along x.
    put(&root.join(CAR).join("v2car").join("models").join("model_normalized.obj"), box_obj([0.1, 0.2, 0.4]).as_bytes());
    let roots = DatasetRoots { shapenet: Some(root), shapenet_version: ShapeNetVersion::V2, ..DatasetRoots::default() };
    let index = ShapeIndex::scan(&roots, &IndexOptions::default(), &Warnings::default()).unwrap();
    let rec = index.get(&key(Category::Car, "v2car")).unwrap();
    assert!(rec.mesh.as_ref().unwrap().ends_with("v2car/models/model_normalized.obj"));
    let mesh = rec.read_mesh().unwrap();
    // In the v1 frame the car's length runs along x: extents (0.8, 0.4, 0.2).
    let bb = mesh.bounding_box();
    let ext = [bb.max[0] - bb.min[0], bb.max[1] - bb.min[1], bb.max[2] - bb.min[2]];
    for (got, want) in ext.iter().zip([0.8, 0.4, 0.2]) {
        assert!((got - want).abs() < 1e-6, "{ext:?}");
    }
    // Vertex by vertex: the OBJ's (x, y, z) is (-z, y, x) after loading. The first OBJ
    // vertex is (-0.1, -0.2, -0.4), the front-most point of v2 (most negative z).
    assert_eq!(mesh.vertices()[0], [0.4, -0.2, -0.1]);
    // Front (v2 -Z) is now +X.
    assert_eq!(ShapeNetVersion::V2.to_canonical([0.0, 0.0, -1.0]), [1.0, 0.0, 0.0]);
}

#[test]
fn r2n2_split_on_the_fixture() {
    let tree = write_tree();
    let index = ShapeIndex::scan(&tree.roots(), &IndexOptions::default(), &Warnings::default()).unwrap();
    let split = Split::r2n2(&index, 0.8).unwrap();
    // Python: int(5 * 0.8) == 4 chairs and int(3 * 0.8) == 2 cars train, int(1 * 0.8) == 0 benches.
    let train: Vec<String> = split.select(&index, Subset::Train).iter().map(|r| r.key.id.clone()).collect();
    assert_eq!(train, ["car_a", "car_b", "chair_a", "chair_b", "chair_c", "chair_d"]);
    let test: Vec<String> = split.select(&index, Subset::Test).iter().map(|r| r.key.id.clone()).collect();
    assert_eq!(test, ["broken", "car_c", "chair_e"]);
}

// ---------- cache ----------

fn small_prepare() -> PrepareConfig {
    PrepareConfig { sparse_points: 256, dense_points: 512, ..PrepareConfig::default() }
}

#[test]
fn prepare_builds_a_valid_resumable_cache() {
    let tree = write_tree();
    let index = ShapeIndex::scan(&tree.roots(), &IndexOptions::default(), &Warnings::default()).unwrap();
    let cache_dir = tree.root.join("cache");
    let config = small_prepare();
    let cache = ShapeCache::create(&cache_dir, &config, ExistingFiles::Reuse).unwrap();
    let warnings = Warnings::default();
    let summary = prepare_cache(&index, &cache, ExistingFiles::Reuse, &warnings).unwrap();
    assert_eq!(summary.prepared, index.len() - 1);
    assert_eq!(summary.skipped.len(), 1);
    assert_eq!(summary.skipped[0].key, key(Category::Bench, "broken"));
    assert!(summary.skipped[0].reason.contains("broken/model.obj"), "{}", summary.skipped[0].reason);
    // chair_b's binvox has y and z swapped: rejected with a warning, the mesh is voxelized.
    assert!(warnings.any(&["chair_b", "binvox"]), "{:?}", warnings.0.lock().unwrap());

    let a = cache.read(&key(Category::Chair, "chair_a")).unwrap();
    assert_eq!(a.voxel_source, VoxelSource::Binvox);
    assert!(a.voxels.iter().all(|&v| v == 1.0), "the all-occupied binvox");
    let b = cache.read(&key(Category::Chair, "chair_b")).unwrap();
    assert_eq!(b.voxel_source, VoxelSource::Voxelized);
    assert_eq!(summary.voxelized, index.len() - 2, "all but chair_a (and the broken bench)");

    for id in ["chair_a", "chair_b", "car_a"] {
        let cat = if id.starts_with("car") { Category::Car } else { Category::Chair };
        let s = cache.read(&key(cat, id)).unwrap();
        let h = half(id);
        assert_eq!(s.points.len(), 256 * 3);
        assert_eq!(s.dense_points.len(), 512 * 3);
        // Every sample lies on the box's surface: max_a |p_a| / h_a == 1.
        for p in s.points.chunks(3).chain(s.dense_points.chunks(3)) {
            let m = (0..3).map(|a| p[a].abs() / h[a]).fold(0.0f32, f32::max);
            assert!((m - 1.0).abs() < 1e-4, "{id}: {p:?} off the surface");
        }
        // Rows of the Bernstein basis sum to 1 and reproduce the points from the 4x4x4
        // control points P_ijk = min + (i, j, k) / 3 * extent (linear precision).
        let (min, max) = (s.ffd_box.min, s.ffd_box.max);
        for (p, row) in s.points.chunks(3).zip(s.ffd_basis.chunks(64)) {
            let sum: f32 = row.iter().sum();
            assert!((sum - 1.0).abs() < 1e-5);
            assert!(row.iter().all(|&w| (0.0..=1.0).contains(&w)));
            let mut q = [0.0f32; 3];
            for (c, w) in row.iter().enumerate() {
                let ijk = [c / 16, (c / 4) % 4, c % 4];
                for a in 0..3 {
                    q[a] += w * (min[a] + ijk[a] as f32 / 3.0 * (max[a] - min[a]));
                }
            }
            for a in 0..3 {
                assert!((q[a] - p[a]).abs() < 1e-5, "{q:?} vs {p:?}");
            }
        }
        // Unit diagonal of a centred box: scale 1 / (2 |h|), no offset.
        let n = s.normalization(deformnet::geometry::NormalizationKind::UnitDiagonal);
        let diag = 2.0 * (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
        assert!((n.scale - 1.0 / diag).abs() < 1e-5 && n.offset.iter().all(|o| o.abs() < 1e-6), "{n:?}");
    }

    // Resume: everything valid is kept; a corrupted file is rebuilt identically.
    let again = prepare_cache(&index, &cache, ExistingFiles::Reuse, &Warnings::default()).unwrap();
    assert_eq!((again.prepared, again.reused), (0, index.len() - 1));
    let car_a = key(Category::Car, "car_a");
    let before = cache.read(&car_a).unwrap();
    std::fs::write(cache.entry_path(&car_a), b"truncated").unwrap();
    let third = prepare_cache(&index, &cache, ExistingFiles::Reuse, &Warnings::default()).unwrap();
    assert_eq!((third.prepared, third.reused), (1, index.len() - 2));
    assert_eq!(cache.read(&car_a).unwrap(), before, "same seed, same arrays");
}

// ---------- batches ----------

#[test]
fn batches_have_the_documented_shapes_and_ranges() {
    let tree = write_tree();
    let options = IndexOptions { require_renderings: true, ..IndexOptions::default() };
    let index = ShapeIndex::scan(&tree.roots(), &options, &Warnings::default()).unwrap();
    let cache = ShapeCache::create(tree.root.join("cache"), &PrepareConfig::default(), ExistingFiles::Reuse).unwrap();
    prepare_cache(&index, &cache, ExistingFiles::Reuse, &Warnings::default()).unwrap();
    let split = Split::r2n2(&index, 0.8).unwrap();
    let train = split.select(&index, Subset::Train);
    let (pool, pool_skipped) = TemplatePool::cached(&train, &cache);
    assert!(pool_skipped.is_empty(), "{pool_skipped:?}");
    let all: Vec<_> = index.records().iter().collect();
    let warnings = Arc::new(Warnings::default());
    let (dataset, skipped) = ShapeViewDataset::new(
        &all,
        cache.clone(),
        pool,
        Box::new(RandomSameCategory { seed: 1 }),
        DatasetConfig::default(),
        warnings.clone(),
    )
    .unwrap();
    // The broken bench has no renderings and never reached the index.
    assert!(skipped.is_empty(), "{skipped:?}");
    let dataset = Arc::new(dataset);
    let device = Device::flex();
    let loader =
        ShapeViewLoader::new(dataset.clone(), LoaderConfig { batch_size: 3, ..LoaderConfig::default() }).unwrap();
    assert_eq!(loader.num_batches(), 2);

    let mut seen = 0;
    for batch in loader.epoch(0, &device) {
        let batch = batch.unwrap();
        let b = batch.len();
        seen += b;
        assert_eq!(batch.images.dims(), [b, 3, 137, 137]);
        assert_eq!(batch.template_voxels.dims(), [b, 1, 32, 32, 32]);
        assert_eq!(batch.template_points.dims(), [b, 1024, 3]);
        assert_eq!(batch.template_basis.dims(), [b, 1024, 64]);
        assert_eq!(batch.target_points.dims(), [b, 1024, 3]);
        assert_eq!(batch.categories.dims(), [b]);

        let images: Vec<f32> = batch.images.clone().into_data().try_to_vec::<f32>().unwrap();
        let plane = 137 * 137;
        for i in 0..b {
            let img = &images[i * 3 * plane..(i + 1) * 3 * plane];
            assert!(img.iter().all(|v| (-1.0..=1.0).contains(v)));
            // Corner: transparent over white -> (1 - 0.5) / 0.5 = 1 in every channel.
            assert_eq!([img[0], img[plane], img[2 * plane]], [1.0, 1.0, 1.0]);
            // Centre: opaque red -> (1, -1, -1).
            let c = 68 * 137 + 68;
            assert_eq!([img[c], img[plane + c], img[2 * plane + c]], [1.0, -1.0, -1.0]);
        }
        let voxels: Vec<f32> = batch.template_voxels.clone().into_data().try_to_vec::<f32>().unwrap();
        assert!(voxels.iter().all(|&v| v == 0.0 || v == 1.0));
        let cats: Vec<i64> = batch.categories.clone().into_data().convert::<i64>().try_to_vec::<i64>().unwrap();
        let targets: Vec<f32> = batch.target_points.clone().into_data().try_to_vec::<f32>().unwrap();
        for (i, t) in batch.targets.iter().enumerate() {
            assert_eq!(cats[i], t.category.index() as i64);
            let tpl = &batch.templates[i];
            assert_eq!(tpl.category, t.category);
            assert!(split.subset(tpl) == Some(Subset::Train), "templates come from the train split");
            if t.category == Category::Chair {
                assert_ne!(tpl, t, "other train chairs exist");
            }
            assert_eq!(&targets[i * 3072..(i + 1) * 3072], &cache.read_points(t, SampleSet::Sparse).unwrap()[..]);
        }
    }
    // car_c's only view is not an image: left out and reported; the other 6 arrive.
    assert_eq!(seen, dataset.len() - 1);
    let failures = loader.failures();
    assert_eq!(failures.len(), 1);
    assert_eq!(failures[0].key, key(Category::Car, "car_c"));
    assert!(failures[0].reason.contains("00.png"), "{}", failures[0].reason);

    // Same seed and epoch, same batches; the views and templates are drawn per epoch.
    let run = |epoch| -> Vec<(ShapeKey, usize, ShapeKey)> {
        loader
            .epoch(epoch, &device)
            .flat_map(|b| {
                let b = b.unwrap();
                (0..b.len())
                    .map(move |i| (b.targets[i].clone(), b.views[i], b.templates[i].clone()))
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    assert_eq!(run(3), run(3));

    // A shape without a cache file is left out of a new dataset, with the reason.
    std::fs::remove_file(cache.entry_path(&key(Category::Car, "car_a"))).unwrap();
    let (pool, _) = TemplatePool::cached(&train, &cache);
    let (_, skipped) = ShapeViewDataset::new(
        &all,
        cache.clone(),
        pool,
        Box::new(RandomSameCategory { seed: 1 }),
        DatasetConfig::default(),
        warnings,
    )
    .unwrap();
    let left_out: Vec<String> = skipped.iter().map(|s| s.to_string()).collect();
    assert_eq!(left_out.len(), 1, "{left_out:?}");
    assert!(left_out[0].contains("car_a") && left_out[0].contains("prepare the cache"), "{left_out:?}");
}

#[test]
fn unreadable_and_odd_sized_views_are_handled() {
    let tree = write_tree();
    let options = IndexOptions { require_renderings: true, ..IndexOptions::default() };
    let index = ShapeIndex::scan(&tree.roots(), &options, &Warnings::default()).unwrap();
    let cache = ShapeCache::create(tree.root.join("cache"), &small_prepare(), ExistingFiles::Reuse).unwrap();
    prepare_cache(&index, &cache, ExistingFiles::Reuse, &Warnings::default()).unwrap();
    let records: Vec<_> = index.records().iter().filter(|r| r.key.id == "chair_e" || r.key.id == "car_b").collect();
    let pool = TemplatePool::new(records.iter().map(|r| r.key.clone()).collect());
    let warnings = Arc::new(Warnings::default());
    let (dataset, _) = ShapeViewDataset::new(
        &records,
        cache,
        pool,
        Box::new(RandomSameCategory { seed: 0 }),
        DatasetConfig::default(),
        warnings.clone(),
    )
    .unwrap();
    let car = (0..dataset.len()).find(|&i| dataset.key(i).unwrap().id == "car_b").unwrap();
    let chair = 1 - car;
    // Find epochs where the broken / odd view is drawn; P(not within 64 epochs) = 2^-64.
    let e_chair = (0..64).find(|&e| dataset.drawn_view(chair, e) == Some(1)).unwrap();
    let item = dataset.get(chair, e_chair).unwrap();
    assert_eq!(item.view, 0, "01.png is not an image: the next view is used");
    assert!(warnings.any(&["chair_e/rendering/01.png", "skipped view"]), "{:?}", warnings.0.lock().unwrap());
    let e_car = (0..64).find(|&e| dataset.drawn_view(car, e) == Some(0)).unwrap();
    let item = dataset.get(car, e_car).unwrap();
    assert_eq!(item.view, 0);
    assert_eq!(item.image.len(), 3 * 137 * 137, "resized to 137 x 137");
    assert!(warnings.any(&["car_b/rendering/00.png", "100 x 100", "resized"]), "{:?}", warnings.0.lock().unwrap());
}

// ---------- synthetic writer ----------

fn files_under(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn synth_writer_is_deterministic_and_readable_by_the_loaders() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let config = SynthConfig { per_category: 1, views: 2, seed: 11, ..SynthConfig::default() };
    let summary = write_synthetic(a.path(), &config, &Warnings::default()).unwrap();
    write_synthetic(b.path(), &config, &Warnings::default()).unwrap();
    assert_eq!((summary.shapes, summary.images), (5, 10));
    let fa = files_under(a.path());
    let fb = files_under(b.path());
    assert_eq!(fa.len(), 5 * (1 + 1 + 2 + 2) + 1, "obj, binvox, 2 png, 2 txt per shape, synth.json");
    assert!(fa == fb, "two runs with the same seed differ");
    // Refuses to write over an existing dataset unless asked.
    assert!(write_synthetic(a.path(), &config, &Warnings::default()).is_err());

    let options = IndexOptions { require_renderings: true, require_voxels: true, ..IndexOptions::default() };
    let index = ShapeIndex::scan(&summary.roots, &options, &Warnings::default()).unwrap();
    assert_eq!(index.len(), 5, "{:?}", index.skipped());
    for r in index.records() {
        let set = r.renderings.as_ref().unwrap();
        assert_eq!(set.len(), 2);
        let png = image::open(set.image_path(0).unwrap()).unwrap();
        assert_eq!((png.width(), png.height()), (137, 137));
        assert!(r.read_voxels().unwrap().unwrap().dims() == [32, 32, 32]);
        assert!(r.key.id.len() == 32 && r.key.id.chars().all(|c| c.is_ascii_hexdigit()));
    }
    // Another seed, other ids.
    let c = tempfile::tempdir().unwrap();
    let other = write_synthetic(c.path(), &SynthConfig { seed: 12, ..config }, &Warnings::default()).unwrap();
    let other_index = ShapeIndex::scan(&other.roots, &IndexOptions::default(), &Warnings::default()).unwrap();
    assert!(other_index.records().iter().all(|r| index.get(&r.key).is_none()));
}
