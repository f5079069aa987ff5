use super::*;
use crate::data::Category;
use crate::geometry::{Aabb, Normalization, VoxelGrid};

fn small_config() -> PrepareConfig {
    PrepareConfig { sparse_points: 4, dense_points: 6, voxel_resolution: 2, ffd_degree: [1, 1, 1], seed: 3 }
}

fn shape(config: &PrepareConfig) -> CachedShape {
    let r = config.voxel_resolution;
    CachedShape {
        points: (0..config.sparse_points * 3).map(|i| i as f32 * 0.1).collect(),
        dense_points: (0..config.dense_points * 3).map(|i| -(i as f32)).collect(),
        voxels: (0..r * r * r).map(|i| (i % 2) as f32).collect(),
        voxel_translate: [-0.5, -0.25, 0.0],
        voxel_scale: 1.5,
        voxel_source: VoxelSource::Voxelized,
        ffd_box: Aabb { min: [-1.0, -2.0, -3.0], max: [1.0, 2.0, 3.0] },
        ffd_basis: (0..config.sparse_points * config.control_points()).map(|i| i as f32 / 32.0).collect(),
        normalizations: [
            Normalization::new(2.0, [0.1, 0.2, 0.3]).unwrap(),
            Normalization::new(3.0, [0.0, 0.0, 0.0]).unwrap(),
            Normalization::new(0.5, [-1.0, 0.0, 1.0]).unwrap(),
        ],
    }
}

#[test]
fn entry_round_trips_and_partial_reads_match() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config();
    let cache = ShapeCache::create(dir.path(), &config, ExistingFiles::Reuse).unwrap();
    let key = ShapeKey::new(Category::Bench, "b1");
    let s = shape(&config);
    s.write(&cache.entry_path(&key), &config).unwrap();
    assert!(cache.entry_path(&key).ends_with("02828884/b1.npz"));
    assert!(cache.is_valid(&key));
    assert_eq!(cache.read(&key).unwrap(), s);
    assert_eq!(cache.read_points(&key, SampleSet::Sparse).unwrap(), s.points);
    assert_eq!(cache.read_points(&key, SampleSet::Dense).unwrap(), s.dense_points);
    let t = cache.read_template(&key).unwrap();
    assert_eq!((t.points, t.voxels, t.ffd_basis), (s.points.clone(), s.voxels.clone(), s.ffd_basis.clone()));
    // The file is a plain npz: io's reader sees the documented arrays.
    let arrays = crate::io::read_npz_f32(cache.entry_path(&key)).unwrap();
    let names: Vec<&str> = arrays.iter().map(|(n, _)| n.as_str()).collect();
    for want in [
        "points",
        "dense_points",
        "voxels",
        "voxel_box",
        "ffd_box",
        "ffd_basis",
        "meta",
        "norm_unit_diagonal",
        "norm_unit_cube",
        "norm_hemisphere",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    let vb = arrays.iter().find(|(n, _)| n == "voxel_box").unwrap();
    assert_eq!(vb.1.data, [-0.5, -0.25, 0.0, 1.5]);
}

#[test]
fn stale_or_corrupt_entries_are_invalid() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config();
    let cache = ShapeCache::create(dir.path(), &config, ExistingFiles::Reuse).unwrap();
    let key = ShapeKey::new(Category::Sofa, "s");
    assert!(!cache.is_valid(&key), "missing file");

    // A file made with another point count.
    let other = PrepareConfig { sparse_points: 5, ..config.clone() };
    shape(&other).write(&cache.entry_path(&key), &other).unwrap();
    let e = CachedShape::check(&cache.entry_path(&key), &config).unwrap_err().to_string();
    assert!(e.contains("points") && e.contains("[5, 3]") && e.contains("s.npz"), "{e}");

    std::fs::write(cache.entry_path(&key), b"not a zip").unwrap();
    let e = cache.read(&key).unwrap_err();
    assert!(matches!(e, Error::Format { .. }) && e.to_string().contains("s.npz"), "{e}");

    // Reopening with another config is refused unless forced.
    assert!(
        ShapeCache::create(dir.path(), &other, ExistingFiles::Reuse)
            .unwrap_err()
            .to_string()
            .contains("ExistingFiles::Rebuild")
    );
    assert_eq!(ShapeCache::create(dir.path(), &other, ExistingFiles::Rebuild).unwrap().config(), &other);
    assert_eq!(ShapeCache::open(dir.path()).unwrap().config(), &other);
}

#[test]
fn binvox_fit_counts_points_in_or_next_to_occupied_cells() {
    // 4^3 grid over [0, 1]^3 (cells of 0.25) with only cell (1, 2, 3) occupied.
    let mut g = VoxelGrid::new([4, 4, 4], [0.0; 3], 1.0).unwrap();
    g.set(1, 2, 3, true);
    let centre = |x: f32, y: f32, z: f32| [(x + 0.5) * 0.25, (y + 0.5) * 0.25, (z + 0.5) * 0.25];
    assert_eq!(binvox_fit(&g, &[centre(1.0, 2.0, 3.0)]), 1.0);
    assert_eq!(binvox_fit(&g, &[centre(2.0, 3.0, 2.0)]), 1.0, "diagonal neighbour");
    assert_eq!(binvox_fit(&g, &[centre(3.0, 2.0, 3.0)]), 0.0, "two cells away");
    assert_eq!(binvox_fit(&g, &[centre(1.0, 2.0, 3.0), [5.0, 5.0, 5.0], [-1.0, 0.0, 0.0], centre(0.0, 1.0, 3.0)]), 0.5);
}
