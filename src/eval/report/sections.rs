//! The report's figure sections: each draws its PNGs into the report folder and returns the
//! Markdown that shows them.

use std::path::Path;

use super::EvalReport;
use crate::eval::figures::{
    ChartText, GridRow, Panel, Series, grid_captions, labelled_grid, line_chart, scatter_with_diagonal, visual_grid,
};
use crate::eval::reconstruction::GridItem;
use crate::eval::results::{ItemResult, Method};
use crate::eval::tables::paired_cd;
use crate::io::write_png;
use crate::{Error, Result};

/// The sensitivity scatter and, when the run has a metrics log, the training curves.
pub(super) fn figures(report: &EvalReport, out: &Path) -> Result<String> {
    let items = &report.results.items;
    let mut md = String::from("\n## Figures\n");
    let random = paired_cd(items, &Method::RandomTemplate, &Method::NoRtrv);
    let retrieved = paired_cd(items, &Method::Rtrv, &Method::Ours);
    let text = ChartText { title: "Sensitivity to the template", x: "CD(template, truth)", y: "CD(output, truth)" };
    let series = [
        Series { label: "No Rtrv, random template", points: &random },
        Series { label: "Ours, retrieved template", points: &retrieved },
    ];
    let (img, top) = scatter_with_diagonal(&series, &text, 560)?;
    write_png(out.join("sensitivity.png"), &img)?;
    md += &format!(
        "\n![sensitivity](sensitivity.png)\n\nSensitivity to the template: each dot one image, x = CD(template, truth), \
         y = CD(output, truth), both axes 0 to {top:.3}: No Rtrv on a random template ({} images) and Ours on the \
         retrieved template ({} images). Below the diagonal the deformation helped.\n",
        random.len(),
        retrieved.len()
    );
    if let Some(curves) = &report.training {
        let text = ChartText { title: "Training", x: "step", y: "Chamfer distance" };
        let series = [
            Series { label: "train (Chamfer term, mean of each log interval)", points: &curves.train },
            Series { label: "validation, output", points: &curves.validation },
            Series { label: "validation, undeformed template", points: &curves.template },
        ];
        write_png(out.join("training_curves.png"), &line_chart(&series, &text, (720, 400))?)?;
        md += &format!(
            "\n![training curves](training_curves.png)\n\nTraining curves of `{}` (the Chamfer distance in the cache's \
             frame, not the evaluation's).\n",
            curves.log.display()
        );
    }
    Ok(md)
}

/// A grid row's captions: the category, and the Chamfer distances of the template (Rtrv) and of
/// Ours to the truth, as Table 1 measured them for that image.
fn captions(g: &GridItem, results: &[ItemResult]) -> [String; 4] {
    let cd = |method: Method| {
        results
            .iter()
            .find(|r| r.method == method && r.target == g.target.id && r.view == g.view_index)
            .map_or(f64::NAN, |r| r.metrics.cd)
    };
    grid_captions(g.category.name(), cd(Method::Rtrv), cd(Method::Ours))
}

fn names(items: &[GridItem]) -> String {
    items.iter().map(|g| format!("{} {}", g.category.name(), g.target.id)).collect::<Vec<_>>().join("; ")
}

/// The visual grid and, when the dense clouds were kept, the dense grid.
pub(super) fn grids(report: &EvalReport, out: &Path) -> Result<String> {
    let (items, images, sparse_points) = (&report.grid, &report.grid_inputs, report.sparse_points);
    if items.is_empty() {
        return Ok(String::new());
    }
    let rows: Vec<GridRow> = items
        .iter()
        .zip(images)
        .map(|(g, img)| GridRow {
            input: img,
            view: g.view,
            panels: [Panel::Cloud(&g.template), Panel::Cloud(&g.output), Panel::Cloud(&g.truth)],
        })
        .collect();
    let captions: Vec<[String; 4]> = items.iter().map(|g| captions(g, &report.results.items)).collect();
    write_png(out.join("visual_grid.png"), &labelled_grid(&rows, &captions, 192)?)?;
    let mut md = format!(
        "\n![visual grid](visual_grid.png)\n\nVisual grid, one row per image ({}): the input, the retrieved template \
         (blue), Ours (orange), the ground truth (green), {sparse_points} points each, seen from the input's camera.\n",
        names(items)
    );
    let dense_rows: Vec<GridRow> = items
        .iter()
        .zip(images)
        .filter_map(|(g, img)| {
            let d = g.dense.as_ref()?;
            Some(GridRow {
                input: img,
                view: g.view,
                panels: [Panel::Cloud(&d.template), Panel::Cloud(&d.output), Panel::Cloud(&d.truth)],
            })
        })
        .collect();
    if let Some(points) = items.iter().find_map(|g| g.dense.as_ref()).map(|d| d.output.len()) {
        write_png(out.join("dense_output.png"), &visual_grid(&dense_rows, 256)?)?;
        md += &format!(
            "\n![dense output](dense_output.png)\n\nDense output, the same images: the template's {points} dense \
             samples (blue), moved by the lattice offsets the model predicted for its {sparse_points} points (orange), and the \
             truth's {points} samples (green).\n"
        );
    }
    Ok(md)
}

/// The deformed template meshes as OBJ files under `meshes/`, and the grid of input, template
/// mesh, deformed mesh and the truth's mesh.
pub(super) fn meshes(report: &EvalReport, out: &Path) -> Result<String> {
    let dir = out.join("meshes");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    for m in &report.meshes {
        crate::io::write_obj(dir.join(format!("{}.obj", m.name)), &m.deformed)?;
    }
    if report.meshes.is_empty() {
        return Ok(String::new());
    }
    let rows: Vec<GridRow> = report
        .meshes
        .iter()
        .map(|m| GridRow {
            input: &report.grid_inputs[m.item],
            view: report.grid[m.item].view,
            panels: [Panel::Mesh(&m.template), Panel::Mesh(&m.deformed), Panel::Mesh(&m.truth)],
        })
        .collect();
    write_png(out.join("mesh_output.png"), &visual_grid(&rows, 192)?)?;
    Ok(String::from(
        "\n![mesh output](mesh_output.png)\n\nMesh output, the same images: the retrieved template's mesh (blue), its \
         vertices moved by the same FFD (orange, written to `meshes/CATEGORY-TARGET.obj`), and the truth's mesh \
         (green).\n",
    ))
}
