//! `deformnet eval` end to end on a tiny dataset and tiny runs: every table and figure file is
//! written, the figures are drawn (not blank), and results.json parses and agrees with the
//! Markdown.

use std::path::Path;

mod common;
use common::{TinyData, ok, path};

/// Pixels that are not white, and the number of distinct colours.
fn drawn(png: &Path) -> (usize, usize) {
    let img = image::open(png).unwrap_or_else(|e| panic!("{}: {e}", png.display())).to_rgb8();
    let painted = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    (painted, colours.len())
}

#[test]
fn eval_writes_every_table_and_figure() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tiny = TinyData::make(d);
    let (synth, cache, retrieval, out) = (&tiny.synth, &tiny.cache, &tiny.retrieval, d.join("report"));
    let data = ["--synthetic", path(synth)];
    let train = |name: &str, extra: &[&str]| {
        let run = d.join(name);
        tiny.train(&run, extra);
        run
    };
    let main = train("main", &["--retrieval", path(retrieval)]);
    let nortrv = train("nortrv", &["--no-retrieval"]);
    let emd = train("emd", &["--retrieval", path(retrieval), "--loss", "emd"]);
    let variant = format!("no skips={}", path(&main));
    ok(&[
        &["eval", "--checkpoint", path(&main), "--no-retrieval-checkpoint", path(&nortrv)][..],
        &["--emd-checkpoint", path(&emd), "--variant", &variant],
        &data,
        &["--cache", path(cache), "--views", "1", "--out", path(&out)],
    ]
    .concat());

    for (png, (w, h)) in [
        ("sensitivity.png", (560, 560)),
        ("training_curves.png", (720, 400)),
        ("visual_grid.png", (4 * 192, 0)),
        ("dense_output.png", (4 * 256, 0)),
        ("mesh_output.png", (4 * 192, 0)),
    ] {
        let p = out.join(png);
        let (iw, ih) = image::image_dimensions(&p).unwrap_or_else(|e| panic!("{png}: {e}"));
        assert_eq!(iw, w, "{png} width");
        // A grid: a band of column headers above its rows.
        let band = if h > 0 { 0 } else { deformnet::render::label::HEADER_BAND_PX };
        assert!(if h > 0 { ih == h } else { ih > band && (ih - band) % (w / 4) == 0 }, "{png}: {iw}x{ih}");
        let (painted, colours) = drawn(&p);
        assert!(painted > 2000 && colours > 8, "{png}: {painted} painted pixels, {colours} colours");
        if h == 0 {
            // A grid: in every row, each panel (input, template, output, truth) is drawn.
            let img = image::open(&p).unwrap().to_rgb8();
            let cell = w / 4;
            for row in 0..(ih - band) / cell {
                for panel in 0..4 {
                    let inked = (0..cell)
                        .flat_map(|y| (0..cell).map(move |x| (x, y)))
                        .filter(|&(x, y)| img.get_pixel(panel * cell + x, band + row * cell + y).0 != [255, 255, 255])
                        .count();
                    assert!(inked > 100, "{png}: row {row}, panel {panel} has {inked} drawn pixels");
                }
            }
        }
    }
    let meshes: Vec<_> = std::fs::read_dir(out.join("meshes")).unwrap().flatten().collect();
    assert!(!meshes.is_empty(), "no deformed meshes written");
    for m in &meshes {
        let mesh = deformnet::io::read_obj(m.path()).unwrap();
        assert!(!mesh.triangles().is_empty(), "{}", m.path().display());
    }

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let rows = json["rows"].as_array().unwrap();
    for (table, methods) in [
        ("table1", &["Ours", "Rtrv", "No Rtrv"][..]),
        ("table2", &["Ours", "no skips"]),
        ("table3", &["Ours", "EMD-trained"]),
    ] {
        for m in methods {
            let row = rows
                .iter()
                .find(|r| r["table"] == table && r["method"] == *m && r["category"] == "mean")
                .unwrap_or_else(|| panic!("no mean row of {m} in {table}"));
            for field in ["cd", "emd", "fscore_1", "fscore_2"] {
                let v = row[field].as_f64().unwrap_or_else(|| panic!("{table} {m} {field}: {}", row[field]));
                assert!(v.is_finite() && v >= 0.0, "{table} {m} {field} = {v}");
            }
            assert!(row["n_shapes"].as_u64().unwrap() > 0);
            let (cd, emd) = (row["cd"].as_f64().unwrap(), row["emd"].as_f64().unwrap());
            // The table's own section, its "mean" row: CD and EMD of each method, in order.
            let heading = format!("## Table {}", &table[5..]);
            let section = report.split(&heading).nth(1).unwrap_or_else(|| panic!("no {heading}"));
            let section = section.split("\n## ").next().unwrap();
            let mean_row = section.lines().find(|l| l.starts_with("| mean |")).unwrap_or_else(|| panic!("{section}"));
            assert!(
                mean_row.contains(&format!("| {cd:.4} |")) && mean_row.contains(&format!("| {emd:.4} |")),
                "{table} {m}: cd {cd:.4} emd {emd:.4} not in {mean_row}"
            );
        }
    }
    for heading in ["## Table 1", "## Table 2", "## Table 3", "## Dense output"] {
        assert!(report.contains(heading), "report.md lacks {heading}");
    }
    let dense = json["dense"].as_array().unwrap();
    let mean = dense.iter().find(|r| r["category"] == "mean").expect("a dense mean row");
    assert_eq!(mean["points"], 1024);
    assert!(report.contains(&format!("{:.4}", mean["ours"]["cd"].as_f64().unwrap())));
}
