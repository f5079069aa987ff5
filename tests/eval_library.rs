//! The evaluation from Rust ([`run_evaluation`]) on a tiny dataset and tiny runs: its typed
//! report holds what `deformnet eval` writes for the same plan, its table rows are the naive
//! means of its per-image results, and the report it writes reads back.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use deformnet::data::DatasetRoots;
use deformnet::eval::{EvalPlan, Method, ResultsFile, RowCategory, Table, run_evaluation};
use deformnet::progress::NoProgress;

mod common;
use common::{TinyData, ok, path};

/// Equal up to float noise.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()) + 1e-12
}

/// The Markdown section that starts at `heading`, up to the next `## ` heading.
fn section<'a>(md: &'a str, heading: &str) -> &'a str {
    let rest = md.split(heading).nth(1).unwrap_or_else(|| panic!("no {heading} in\n{md}"));
    rest.split("\n## ").next().unwrap()
}

/// Table 1 rows recomputed by hand: per (method, category) the mean CD over the images, and
/// per method the mean of its category means.
fn naive_table1_cd(results: &ResultsFile) -> BTreeMap<(String, String), f64> {
    let mut sums: BTreeMap<(String, String), (f64, usize)> = BTreeMap::new();
    for i in &results.items {
        if [Method::Ours, Method::Rtrv, Method::NoRtrv].contains(&i.method) {
            let e = sums.entry((i.method.name().to_string(), i.category.name().to_string())).or_default();
            e.0 += i.metrics.cd;
            e.1 += 1;
        }
    }
    let mut out: BTreeMap<(String, String), f64> = sums.iter().map(|(k, (s, n))| (k.clone(), s / *n as f64)).collect();
    for m in ["Ours", "Rtrv", "No Rtrv"] {
        let cats: Vec<f64> = out.iter().filter(|((mm, _), _)| mm == m).map(|(_, v)| *v).collect();
        out.insert((m.to_string(), "mean".to_string()), cats.iter().sum::<f64>() / cats.len() as f64);
    }
    out
}

/// The tiny dataset's folders and two 2-step runs: `(synth, cache, main, nortrv)`.
fn tiny_runs(d: &Path) -> [PathBuf; 4] {
    let tiny = TinyData::make(d);
    let (main, nortrv) = (d.join("main"), d.join("nortrv"));
    tiny.train(&main, &["--retrieval", path(&tiny.retrieval)]);
    tiny.train(&nortrv, &["--no-retrieval"]);
    [tiny.synth, tiny.cache, main, nortrv]
}

#[test]
fn the_library_evaluation_matches_the_command_and_a_naive_recomputation() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let [synth, cache, main, nortrv] = tiny_runs(d);
    let cli_out = d.join("cli-report");
    ok(&[
        &["eval", "--checkpoint", path(&main), "--no-retrieval-checkpoint", path(&nortrv)][..],
        &["--synthetic", path(&synth), "--cache", path(&cache), "--views", "2", "--out", path(&cli_out)],
    ]
    .concat());
    let cli = ResultsFile::read(cli_out.join(ResultsFile::FILE)).unwrap();

    let mut plan = EvalPlan::new(&main, DatasetRoots::synthetic(&synth), &cache);
    plan.no_retrieval_checkpoint = Some(nortrv.clone());
    plan.views = 2;
    let device = deformnet::backend::device(deformnet::backend::BackendKind::Flex, None).unwrap();
    let report = run_evaluation(&plan, &device, Arc::new(NoProgress)).unwrap();
    let lib = &report.results;

    // The same images, methods and numbers as the command's results.json.
    assert_eq!(lib.items.len(), cli.items.len());
    for (a, b) in lib.items.iter().zip(&cli.items) {
        assert_eq!(
            (&a.method, a.category, &a.target, a.view, &a.template),
            (&b.method, b.category, &b.target, b.view, &b.template)
        );
        assert!(close(a.metrics.cd, b.metrics.cd) && close(a.metrics.emd, b.metrics.emd), "{a:?} vs {b:?}");
    }
    assert_eq!(lib.rows.len(), cli.rows.len());
    for (a, b) in lib.rows.iter().zip(&cli.rows) {
        assert_eq!((a.table, &a.method, a.category, a.n_images), (b.table, &b.method, b.category, b.n_images));
        assert!(close(a.cd, b.cd) && close(a.emd, b.emd) && close(a.fscore_1, b.fscore_1), "{a:?} vs {b:?}");
    }
    assert_eq!(lib.dense.len(), cli.dense.len());
    assert_eq!(
        (lib.run.checkpoint_step, lib.run.no_retrieval_step),
        (cli.run.checkpoint_step, cli.run.no_retrieval_step)
    );

    // Table 1 against the naive means of the per-image results.
    let naive = naive_table1_cd(lib);
    let table1 = lib.table(Table::Table1);
    assert_eq!(table1.len(), naive.len());
    for r in &table1 {
        let want = naive[&(r.method.name().to_string(), r.category.name().to_string())];
        assert!(close(r.cd, want), "{} {}: {} vs naive {want}", r.method, r.category, r.cd);
    }
    let ours_mean = table1.iter().find(|r| r.method == Method::Ours && r.category == RowCategory::Mean).unwrap();
    // 5 shapes per category, 3D-R2N2's split: int(5 * 0.8) = 4 train, 1 test; 2 views each.
    assert_eq!((ours_mean.n_shapes, ours_mean.n_images), (2, 4));

    // The written report: results.json reads back to the same rows, Table 1 reads as the command's.
    let lib_out = d.join("lib-report");
    let md = report.write(&lib_out).unwrap();
    assert_eq!(std::fs::read_to_string(lib_out.join("report.md")).unwrap(), md);
    let back = ResultsFile::read(lib_out.join(ResultsFile::FILE)).unwrap();
    assert_eq!(back.rows.len(), lib.rows.len());
    assert!(back.rows.iter().zip(&lib.rows).all(|(a, b)| a.method == b.method && close(a.cd, b.cd)));
    let cli_md = std::fs::read_to_string(cli_out.join("report.md")).unwrap();
    assert_eq!(section(&md, "## Table 1"), section(&cli_md, "## Table 1"));
    assert_eq!(section(&md, "## Dense output"), section(&cli_md, "## Dense output"));
    for png in ["sensitivity.png", "training_curves.png", "visual_grid.png", "dense_output.png", "mesh_output.png"] {
        assert!(Path::new(&lib_out.join(png)).is_file(), "{png} not written");
    }
}
