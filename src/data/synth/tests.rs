//! Generator and renderer checks on every category.

use std::collections::HashMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::geometry::{Vec3, cross, norm, sub};
use crate::render::{Camera, R2N2_FOV_DEG, R2N2_IMAGE_SIZE, render_mesh};

/// Area-weighted uniform samples on the surface (independent of geometry::sample_surface).
fn sample(mesh: &TriMesh, n: usize, seed: u64) -> Vec<Vec3> {
    let mut cdf = Vec::with_capacity(mesh.triangles().len());
    let mut total = 0.0f64;
    for f in 0..mesh.triangles().len() {
        let [a, b, c] = mesh.corners(f);
        total += 0.5 * norm(cross(sub(b, a), sub(c, a))) as f64;
        cdf.push(total);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let x = rng.random::<f64>() * total;
            let f = cdf.partition_point(|&c| c < x).min(cdf.len() - 1);
            let [a, b, c] = mesh.corners(f);
            let (r1, r2) = (rng.random::<f32>().sqrt(), rng.random::<f32>());
            let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
            std::array::from_fn(|k| wa * a[k] + wb * b[k] + wc * c[k])
        })
        .collect()
}

/// Symmetric Chamfer distance by brute force: the mean nearest-neighbour distance each way,
/// averaged.
fn chamfer_brute(a: &[Vec3], b: &[Vec3]) -> f64 {
    let one_way = |x: &[Vec3], y: &[Vec3]| {
        x.iter().map(|p| y.iter().map(|q| norm(sub(*p, *q))).fold(f32::MAX, f32::min) as f64).sum::<f64>()
            / x.len() as f64
    };
    0.5 * (one_way(a, b) + one_way(b, a))
}

/// Points with a k-d tree over them, for nearest-neighbour queries on many points.
struct Cloud {
    points: Vec<Vec3>,
    tree: kiddo::KdTree<f32, 3>,
}

impl Cloud {
    fn new(points: Vec<Vec3>) -> Cloud {
        let mut tree: kiddo::KdTree<f32, 3> = kiddo::KdTree::new();
        points.iter().enumerate().for_each(|(i, p)| tree.add(p, i as u64));
        Cloud { points, tree }
    }
}

/// [`chamfer_brute`] with k-d tree queries.
fn chamfer(a: &Cloud, b: &Cloud) -> f64 {
    let one_way = |x: &Cloud, y: &Cloud| {
        let sum: f64 =
            x.points.iter().map(|p| (y.tree.nearest_one::<kiddo::SquaredEuclidean>(p).distance as f64).sqrt()).sum();
        sum / x.points.len() as f64
    };
    0.5 * (one_way(a, b) + one_way(b, a))
}

/// Largest distance from a vertex's mirror image through z = 0 to the nearest vertex, among
/// vertices whose x is within `window` (a mirror image keeps x); `f32::MAX` if none is.
fn mirror_mismatch(vertices: &[Vec3], window: f32) -> f32 {
    let mut sorted = vertices.to_vec();
    sorted.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut worst = 0.0f32;
    for p in vertices {
        let q = [p[0], p[1], -p[2]];
        let start = sorted.partition_point(|v| v[0] < q[0] - window);
        let best = sorted[start..]
            .iter()
            .take_while(|v| v[0] <= q[0] + window)
            .map(|v| norm(sub(*v, q)))
            .fold(f32::MAX, f32::min);
        worst = worst.max(best);
    }
    worst
}

#[test]
fn generation_is_deterministic_per_seed() {
    for c in Category::ALL {
        let a = generate(c, 7).unwrap();
        let b = generate(c, 7).unwrap();
        assert_eq!(a, b, "{c}");
        let other = generate(c, 8).unwrap();
        assert_ne!(a.mesh.vertices(), other.mesh.vertices(), "{c}: seeds 7 and 8 gave the same shape");
    }
    // Same seed, different categories: independent streams (not just different builders).
    let chair = generate(Category::Chair, 3).unwrap();
    assert!(chair.description.starts_with("chair"), "{}", chair.description);
}

#[test]
fn every_mesh_is_valid_normalised_closed_and_symmetric() {
    for c in Category::ALL {
        for seed in 0..64 {
            let s = generate(c, seed).unwrap();
            let m = &s.mesh;
            let what = format!("{c} seed {seed} ({})", s.description);
            assert!(!m.triangles().is_empty() && m.triangles().len() <= 5000, "{what}: {} faces", m.triangles().len());
            assert!(m.vertices().iter().flatten().all(|x| x.is_finite()), "{what}");
            let min_area = m.face_areas().into_iter().fold(f32::MAX, f32::min);
            assert!(min_area > 1e-9, "{what}: degenerate face of area {min_area}");
            let bb = m.bounding_box();
            assert!((bb.diagonal() - 1.0).abs() < 1e-5, "{what}: diagonal {}", bb.diagonal());
            assert!(bb.center().iter().all(|x| x.abs() < 1e-5), "{what}: centre {:?}", bb.center());
            // Mirror symmetry about z = 0: each vertex's mirror image is (nearly) a vertex.
            let worst = mirror_mismatch(m.vertices(), 1e-4);
            assert!(worst < 1e-5, "{what}: asymmetric by {worst}");
            // Closed and consistently oriented: every directed edge has exactly one reverse.
            let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
            for t in m.triangles() {
                for k in 0..3 {
                    *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
                }
            }
            assert!(edges.iter().all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1)), "{what}: not closed");
            assert!(parts::signed_volume(m) > 0.0, "{what}: faces point inwards");
        }
    }
}

#[test]
fn shapes_face_front_with_up_y() {
    for seed in 0..64 {
        for c in [Category::Chair, Category::Sofa, Category::Airplane] {
            // The highest point (chair and sofa backs, the airplane's fin) is at the rear.
            let m = generate(c, seed).unwrap().mesh;
            let top = m.vertices().iter().copied().fold([0.0, f32::MIN, 0.0], |a, p| if p[1] > a[1] { p } else { a });
            assert!(top[0] < 0.0, "{c} seed {seed}: highest point {top:?} is not behind");
        }
        let e = generate(Category::Car, seed).unwrap().mesh.bounding_box().extent();
        assert!(e[0] > 1.5 * e[2] && e[0] > e[1], "car seed {seed}: extent {e:?} not longest along x");
        let e = generate(Category::Bench, seed).unwrap().mesh.bounding_box().extent();
        assert!(e[2] > e[0], "bench seed {seed}: extent {e:?} not longest along z");
    }
}

#[test]
fn shapes_of_a_category_differ() {
    // The floor: the Chamfer distance between two independent samplings of one surface is
    // sampling noise alone (0.003 to 0.009 here at 8192 points, depending on the surface
    // area) and varies by only about 2 % (one standard deviation) between pairs of sample
    // seeds. Two shapes of a category must be 1.25 times the noise of either: more than 10
    // standard deviations, so no two seeds give the same shape up to sampling.
    const N: usize = 8192;
    const SHAPES: u64 = 8;
    for c in Category::ALL {
        let shapes: Vec<TriMesh> = (0..SHAPES).map(|s| generate(c, s).unwrap().mesh).collect();
        let clouds: Vec<Cloud> = shapes.iter().zip(0..).map(|(m, i)| Cloud::new(sample(m, N, i))).collect();
        let noise: Vec<f64> = shapes
            .iter()
            .zip(0..)
            .map(|(m, i)| chamfer(&clouds[i as usize], &Cloud::new(sample(m, N, 1000 + i))))
            .collect();
        for i in 0..clouds.len() {
            for j in i + 1..clouds.len() {
                let d = chamfer(&clouds[i], &clouds[j]);
                let floor = 1.25 * noise[i].max(noise[j]);
                assert!(d > floor, "{c} seeds {i} and {j}: Chamfer {d:.4} below {floor:.4} (1.25 x sampling noise)");
            }
        }
    }
}

#[test]
fn tree_chamfer_matches_brute_force() {
    let m = generate(Category::Chair, 0).unwrap().mesh;
    let (a, b) = (sample(&m, 300, 1), sample(&m, 250, 2));
    let fast = chamfer(&Cloud::new(a.clone()), &Cloud::new(b.clone()));
    let brute = chamfer_brute(&a, &b);
    assert!((fast - brute).abs() < 1e-6 * brute, "{fast} vs {brute}");
}

#[test]
fn sampled_views_follow_r2n2_ranges() {
    let views = sample_views(5, 500);
    assert_eq!(views.len(), 500);
    assert_eq!(views, sample_views(5, 500));
    assert_ne!(views, sample_views(6, 500));
    for v in &views {
        assert!((0.0..360.0).contains(&v.azimuth_deg), "{v:?}");
        assert!((25.0..30.0).contains(&v.elevation_deg), "{v:?}");
        assert!((0.69 * 1.75..0.95 * 1.75).contains(&v.distance), "{v:?}");
        assert_eq!((v.inplane_deg, v.fov_deg), (0.0, R2N2_FOV_DEG));
    }
    // Spread over the whole ranges (each quarter of the azimuth circle is used).
    for q in 0..4 {
        assert!(views.iter().any(|v| (v.azimuth_deg / 90.0) as usize == q));
    }
    assert!(sample_views(1, 0).is_empty());
    // Closed form: at the nearest distance, a sphere of radius 0.5 (the bounding sphere of
    // any unit-diagonal object) at the origin projects to a disc of radius
    // f r / sqrt(d^2 - r^2) pixels, f = (137 / 2) / tan(fov / 2): inside the half frame.
    let d = (DISTANCE_RATIO_RANGE.0 * 1.75) as f64;
    let f = 68.5 / (0.5 * (R2N2_FOV_DEG as f64).to_radians()).tan();
    assert!(f * 0.5 / (d * d - 0.25).sqrt() < 68.5);
}

#[test]
fn objects_fit_in_the_frame_of_every_sampled_view() {
    let size = R2N2_IMAGE_SIZE as f32;
    for c in Category::ALL {
        for seed in 0..16 {
            let m = generate(c, seed).unwrap().mesh;
            for v in sample_views(seed, 8) {
                let cam = Camera::from_view(&v, R2N2_IMAGE_SIZE, R2N2_IMAGE_SIZE).unwrap();
                for &p in m.vertices() {
                    let [x, y, _] = cam.project(p).unwrap();
                    assert!(
                        x >= 0.0 && x < size && y >= 0.0 && y < size,
                        "{c} seed {seed} {v:?}: vertex at ({x}, {y})"
                    );
                }
            }
        }
    }
}

#[test]
fn silhouette_matches_projected_surface_samples() {
    let size = R2N2_IMAGE_SIZE as i64;
    for c in Category::ALL {
        for seed in 0..3 {
            let shape = generate(c, seed).unwrap();
            for v in sample_views(100 + seed, 2) {
                let cam = Camera::from_view(&v, R2N2_IMAGE_SIZE, R2N2_IMAGE_SIZE).unwrap();
                let img = render_mesh(&shape.mesh, &cam, shape.color);
                let alpha = |x: i64, y: i64| img.get_pixel(x as u32, y as u32)[3];
                let pts = sample(&shape.mesh, 20000, seed);
                let mut footprint = vec![false; (size * size) as usize];
                let mut inside = 0usize;
                for p in &pts {
                    let [x, y, _] = cam.project(*p).unwrap();
                    let (px, py) = (x.floor() as i64, y.floor() as i64);
                    assert!((0..size).contains(&px) && (0..size).contains(&py));
                    footprint[(py * size + px) as usize] = true;
                    inside += usize::from(alpha(px, py) > 0);
                }
                let frac = inside as f64 / pts.len() as f64;
                assert!(frac >= 0.95, "{c} seed {seed}: only {frac:.3} of the samples fall in the mask");
                // Every solidly covered pixel is within 2 pixels of some projected sample.
                let near_footprint = |x: i64, y: i64| {
                    (-2..=2).any(|dy: i64| {
                        (-2..=2).any(|dx: i64| {
                            let (u, w) = (x + dx, y + dy);
                            (0..size).contains(&u) && (0..size).contains(&w) && footprint[(w * size + u) as usize]
                        })
                    })
                };
                let (mut mask, mut covered) = (0usize, 0usize);
                for y in 0..size {
                    for x in 0..size {
                        if alpha(x, y) >= 128 {
                            mask += 1;
                            covered += usize::from(near_footprint(x, y));
                        }
                    }
                }
                assert!(mask > 200, "{c} seed {seed}: mask of {mask} pixels");
                let frac = covered as f64 / mask as f64;
                assert!(frac >= 0.99, "{c} seed {seed}: {frac:.3} of the mask is near the samples");
            }
        }
    }
}

/// datasets/README.md shows each category's parameter tables exactly as the typed tables
/// render them. (Read at run time, so that a README edit needs no rebuild.)
#[test]
fn readme_shows_the_parameter_tables() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/datasets/README.md");
    let readme = std::fs::read_to_string(path).unwrap();
    let missing: Vec<String> = Category::ALL
        .into_iter()
        .map(|c| (c, parameter_tables(c)))
        .filter(|(_, tables)| !readme.contains(tables))
        .map(|(c, tables)| format!("{c}, as rendered:\n{tables}"))
        .collect();
    assert!(missing.is_empty(), "{path} lacks the tables of {}", missing.join("\n"));
}

#[test]
fn tables_render_as_written_by_hand() {
    let sled = chair::SledParams { radius: 0.01..0.018, inset: 0.0..0.03, overhang: 0.0..0.05, lean: 0.0..0.08 };
    let expected = "| parameter | value | meaning |\n| --- | --- | --- |\n\
        | `radius` | 0.01..0.018 | Tube radius, metres. |\n\
        | `inset` | 0..0.03 | Inset of the runners from the seat's sides, metres. |\n\
        | `overhang` | 0..0.05 | How far the runners reach beyond the seat's front and back, metres. |\n\
        | `lean` | 0..0.08 | How far the uprights lean in towards the seat's middle, metres. |\n";
    assert_eq!(params::list_table(&params::rows_of(&sled)), expected);
    let swivel = params::rows_of(&chair::CHAIR.swivel);
    assert_eq!((swivel[0].name.as_str(), swivel[0].value.as_str()), ("spokes", "5 0.8, 4 0.2"));
    assert_eq!(swivel[5].value, "p 0.5");
    let back = params::rows_of(&chair::CHAIR);
    let slats = back.iter().find(|r| r.name == "back.slats").map(|r| r.value.as_str());
    assert_eq!(slats, Some("2..=6"));
    let kinds = [("a".to_string(), params::rows_of(&sled)), ("b".to_string(), params::rows_of(&chair::CHAIR.sled))];
    let by_kind = params::kind_table(&kinds);
    assert!(by_kind.starts_with("| parameter | a | b | meaning |\n| --- | --- | --- | --- |\n"));
    assert!(by_kind.contains(
        "| `lean` | 0..0.08 | 0..0.08 | How far the uprights lean in towards the seat's middle, metres. |\n"
    ));
}

/// The per-kind tables are indexed by the kind's discriminant.
#[test]
fn kind_tables_follow_the_enums() {
    for (i, (kind, _)) in airplane::KINDS.iter().enumerate() {
        assert_eq!(*kind as usize, i, "{kind:?}");
    }
    for (i, (body, _)) in car::BODIES.iter().enumerate() {
        assert_eq!(*body as usize, i, "{body:?}");
    }
}
