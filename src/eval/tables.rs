//! The tables from the per-image results: means per category and method, the mean of the
//! category means, their Markdown, and the paired values the sensitivity figure plots.

use std::collections::{BTreeMap, BTreeSet};

use super::metrics::PointMetrics;
use super::results::{ItemResult, Method, ResultRow, RowCategory, Table};
use crate::data::Category;

/// `(x, y)` CD pairs over the images that both methods reconstructed.
pub fn paired_cd(items: &[ItemResult], x: &Method, y: &Method) -> Vec<(f64, f64)> {
    let key = |i: &ItemResult| (i.target.clone(), i.view);
    let xs: BTreeMap<(String, usize), f64> =
        items.iter().filter(|i| i.method == *x).map(|i| (key(i), i.metrics.cd)).collect();
    items.iter().filter(|i| i.method == *y).filter_map(|i| xs.get(&key(i)).map(|&cx| (cx, i.metrics.cd))).collect()
}

/// Per-category means of each of `methods` (in that order), then the mean of the category means.
pub fn table_rows(table: Table, items: &[ItemResult], methods: &[Method]) -> Vec<ResultRow> {
    let mut groups: BTreeMap<(usize, Category), Vec<&ItemResult>> = BTreeMap::new();
    for it in items {
        let Some(m) = methods.iter().position(|m| *m == it.method) else { continue };
        groups.entry((m, it.category)).or_default().push(it);
    }
    let mut rows = Vec::new();
    let mut by_method: BTreeMap<usize, Vec<ResultRow>> = BTreeMap::new();
    for ((m, c), group) in &groups {
        let n = group.len() as f64;
        let mean = |f: &dyn Fn(&PointMetrics) -> f64| group.iter().map(|i| f(&i.metrics)).sum::<f64>() / n;
        let shapes: BTreeSet<&str> = group.iter().map(|i| i.target.as_str()).collect();
        let row = ResultRow {
            table,
            method: methods[*m].clone(),
            category: RowCategory::Category(*c),
            cd: mean(&|m| m.cd),
            emd: mean(&|m| m.emd),
            fscore_1: mean(&|m| m.fscore_1),
            fscore_2: mean(&|m| m.fscore_2),
            n_shapes: shapes.len(),
            n_images: group.len(),
        };
        by_method.entry(*m).or_default().push(row.clone());
        rows.push(row);
    }
    for (m, cats) in by_method {
        let n = cats.len() as f64;
        let mean = |f: &dyn Fn(&ResultRow) -> f64| cats.iter().map(f).sum::<f64>() / n;
        rows.push(ResultRow {
            table,
            method: methods[m].clone(),
            category: RowCategory::Mean,
            cd: mean(&|r| r.cd),
            emd: mean(&|r| r.emd),
            fscore_1: mean(&|r| r.fscore_1),
            fscore_2: mean(&|r| r.fscore_2),
            n_shapes: cats.iter().map(|r| r.n_shapes).sum(),
            n_images: cats.iter().map(|r| r.n_images).sum(),
        });
    }
    rows
}

/// The methods and categories of `rows`, each in order of first appearance.
fn columns(rows: &[ResultRow]) -> (Vec<&Method>, Vec<RowCategory>) {
    let mut methods: Vec<&Method> = Vec::new();
    let mut categories: Vec<RowCategory> = Vec::new();
    for r in rows {
        if !methods.contains(&&r.method) {
            methods.push(&r.method);
        }
        if !categories.contains(&r.category) {
            categories.push(r.category);
        }
    }
    (methods, categories)
}

/// A table of `rows` as Markdown: per category, CD and EMD of each method and each method's CD
/// over `baseline`'s, then the F-scores.
pub fn table_markdown(rows: &[ResultRow], baseline: &Method) -> String {
    let (methods, categories) = columns(rows);
    let get = |m: &Method, c: RowCategory| rows.iter().find(|r| r.method == *m && r.category == c);
    let others: Vec<&Method> = methods.iter().copied().filter(|m| *m != baseline).collect();
    let head =
        |metric: &str, ms: &[&Method]| ms.iter().map(|m| format!("{m} {metric}")).collect::<Vec<_>>().join(" | ");
    let ratios = others.iter().map(|m| format!("{m}/{baseline} CD")).collect::<Vec<_>>().join(" | ");
    let mut s = format!("| category | {} | {} | {ratios} | shapes |\n", head("CD", &methods), head("EMD", &methods));
    s += &format!("|---|{}---|\n", "---|".repeat(2 * methods.len() + others.len()));
    for &c in &categories {
        let cell = |m: &Method, f: fn(&ResultRow) -> f64| get(m, c).map_or("-".into(), |r| format!("{:.4}", f(r)));
        let cds: Vec<String> = methods.iter().map(|m| cell(m, |r| r.cd)).collect();
        let emds: Vec<String> = methods.iter().map(|m| cell(m, |r| r.emd)).collect();
        let ratio: Vec<String> = others
            .iter()
            .map(|m| match (get(m, c), get(baseline, c)) {
                (Some(o), Some(t)) if t.cd > 0.0 => format!("{:.3}", o.cd / t.cd),
                _ => "-".into(),
            })
            .collect();
        let shapes = get(methods[0], c).map_or(0, |r| r.n_shapes);
        s += &format!("| {c} | {} | {} | {} | {shapes} |\n", cds.join(" | "), emds.join(" | "), ratio.join(" | "));
    }
    s += &format!("\n| category | {} | {} |\n", head("F@1%", &methods), head("F@2%", &methods));
    s += &format!("|---|{}\n", "---|".repeat(2 * methods.len()));
    for &c in &categories {
        let cell = |m: &Method, f: fn(&ResultRow) -> f64| get(m, c).map_or("-".into(), |r| format!("{:.3}", f(r)));
        let f1: Vec<String> = methods.iter().map(|m| cell(m, |r| r.fscore_1)).collect();
        let f2: Vec<String> = methods.iter().map(|m| cell(m, |r| r.fscore_2)).collect();
        s += &format!("| {c} | {} | {} |\n", f1.join(" | "), f2.join(" | "));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(method: Method, category: Category, target: &str, cd: f64) -> ItemResult {
        ItemResult {
            method,
            category,
            target: target.into(),
            view: 0,
            template: "t".into(),
            metrics: PointMetrics { cd, emd: 2.0 * cd, fscore_1: 0.5, fscore_2: 1.0 },
        }
    }

    /// Category rows are means over images, the "mean" row the mean of the category rows, and
    /// the Markdown shows the same numbers.
    #[test]
    fn rows_average_images_then_categories_and_the_markdown_matches() {
        let items = vec![
            item(Method::Ours, Category::Chair, "a", 1.0),
            item(Method::Ours, Category::Chair, "a", 3.0),
            item(Method::Ours, Category::Car, "b", 6.0),
            item(Method::Rtrv, Category::Chair, "a", 4.0),
            item(Method::Rtrv, Category::Car, "b", 8.0),
        ];
        let rows = table_rows(Table::Table1, &items, &[Method::Ours, Method::Rtrv, Method::NoRtrv]);
        let find = |m: Method, c: RowCategory| rows.iter().find(|r| r.method == m && r.category == c).unwrap();
        let chair = RowCategory::Category(Category::Chair);
        assert_eq!(
            (find(Method::Ours, chair).cd, find(Method::Ours, chair).n_images, find(Method::Ours, chair).n_shapes),
            (2.0, 2, 1)
        );
        assert_eq!(find(Method::Ours, RowCategory::Mean).cd, 4.0); // (2 + 6) / 2, not (1 + 3 + 6) / 3
        assert_eq!(find(Method::Rtrv, RowCategory::Mean).emd, 12.0);
        let md = table_markdown(&rows, &Method::Rtrv);
        assert!(md.contains("| chair | 2.0000 | 4.0000 | 4.0000 | 8.0000 | 0.500 | 1 |"), "{md}");
        assert!(md.contains("| mean | 4.0000 | 6.0000 | 8.0000 | 12.0000 | 0.667 |"), "{md}");
    }

    /// Pairs join the two methods' images by target and view; images of only one are left out.
    #[test]
    fn paired_cd_joins_by_target_and_view() {
        let mut lone = item(Method::Ours, Category::Car, "c", 9.0);
        lone.view = 3;
        let items = vec![
            item(Method::Rtrv, Category::Chair, "a", 4.0),
            item(Method::Ours, Category::Chair, "a", 1.0),
            item(Method::Rtrv, Category::Car, "b", 8.0),
            lone,
        ];
        assert_eq!(paired_cd(&items, &Method::Rtrv, &Method::Ours), vec![(4.0, 1.0)]);
    }
}
