//! The line pass that prepares an OBJ file for `tobj` and explains its errors.
//!
//! tobj alone would (a) turn `f`/`l` lines with two indices into zero-area triangles,
//! so a file cut inside a face line reads without error, (b) split the mesh at every
//! `o`/`g`/`usemtl` and renumber each part's vertices in order of first use, dropping
//! unused ones and duplicating shared ones, and (c) report errors without a line number.
//! This pass rejects short faces, keeps only `v` and `f` lines so there is one part, and
//! puts first a fan face over every vertex, which makes tobj's first-use order the
//! file's order; those fan triangles are dropped again after parsing.

use std::collections::HashMap;

/// The filtered text handed to tobj and what the pass learned about the file.
pub(super) struct Scan {
    /// The text handed to tobj (the synthetic fan face first).
    pub filtered: String,
    /// Vertices (`v` lines) in the file.
    pub vertex_count: usize,
    /// Triangles of the file's faces, fan-triangulated.
    pub triangle_count: usize,
    /// Leading triangles of the synthetic fan face, to drop from tobj's output.
    pub synthetic_triangles: usize,
    /// Material names and the material of every triangle, when asked for.
    pub materials: Option<(Vec<String>, Vec<Option<usize>>)>,
}

fn keyword(line: &str) -> Option<&str> {
    line.split_whitespace().next()
}

/// Checks face arities, counts vertices and triangles, and records materials.
pub(super) fn scan(text: &str, want_materials: bool) -> Result<Scan, String> {
    let mut body = String::with_capacity(text.len());
    let (mut vertex_count, mut triangle_count) = (0usize, 0usize);
    let mut names: Vec<String> = Vec::new();
    let mut by_name: HashMap<String, usize> = HashMap::new();
    let mut per_face: Vec<Option<usize>> = Vec::new();
    let mut current: Option<usize> = None;
    for (n, line) in text.lines().enumerate() {
        match keyword(line) {
            Some("v") => {
                vertex_count += 1;
                body.push_str(line);
            }
            Some("f") => {
                let k = line.split_whitespace().count() - 1;
                if k < 3 {
                    return Err(format!(
                        "line {}: a face needs at least 3 vertices, found {k} (is the file truncated?)",
                        n + 1
                    ));
                }
                triangle_count += k - 2;
                if want_materials {
                    per_face.extend(std::iter::repeat_n(current, k - 2));
                }
                body.push_str(line);
            }
            Some("usemtl") if want_materials => {
                let name = line.trim_start()["usemtl".len()..].trim();
                current = (!name.is_empty()).then(|| {
                    *by_name.entry(name.to_string()).or_insert_with(|| {
                        names.push(name.to_string());
                        names.len() - 1
                    })
                });
            }
            _ => {}
        }
        // Blank lines stand in for the dropped ones, so line numbers stay the file's.
        body.push('\n');
    }
    let mut filtered = String::with_capacity(body.len() + 8 * vertex_count + 8);
    let mut synthetic_triangles = 0;
    if vertex_count > 0 {
        // A fan over 1..=n (padded to three corners) touches every vertex in file order.
        filtered.push('f');
        for i in 1..=vertex_count.max(3) {
            filtered.push(' ');
            filtered.push_str(&i.min(vertex_count).to_string());
        }
        filtered.push('\n');
        synthetic_triangles = vertex_count.max(3) - 2;
    }
    filtered.push_str(&body);
    let materials = want_materials.then_some((names, per_face));
    Ok(Scan { filtered, vertex_count, triangle_count, synthetic_triangles, materials })
}

/// Turns a tobj error into a message with the offending line where one can be found.
pub(super) fn explain(text: &str, vertex_count: usize, err: tobj::LoadError) -> String {
    match first_bad_line(text, vertex_count) {
        Some((line, msg)) => format!("line {line}: {msg}"),
        None => format!("OBJ parse error: {err}"),
    }
}

/// Re-checks `v` and `f` lines the way tobj reads them; only run after tobj failed.
fn first_bad_line(text: &str, vertex_count: usize) -> Option<(usize, String)> {
    let mut seen = 0usize;
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let problem = match words.next() {
            Some("v") => {
                seen += 1;
                bad_vertex(words.collect())
            }
            Some("f") => words.find_map(|w| bad_face_corner(w, seen, vertex_count)),
            _ => None,
        };
        if let Some(p) = problem {
            return Some((n + 1, p));
        }
    }
    None
}

fn bad_vertex(values: Vec<&str>) -> Option<String> {
    if !matches!(values.len(), 3 | 4 | 6) {
        return Some(format!(
            "a `v` line needs x y z (optionally w, or r g b), found {} values (is the file truncated?)",
            values.len()
        ));
    }
    let check = if values.len() == 4 { 4 } else { 3 };
    if let Some(bad) = values[..check].iter().find(|s| s.parse::<f32>().is_err()) {
        return Some(format!("`{bad}` in a `v` line is not a number"));
    }
    if values.len() == 4 && values[3].parse::<f32>() == Ok(0.0) {
        return Some("a `v` line has w = 0".into());
    }
    None
}

/// `seen`: vertices defined so far (relative indices count back from there).
fn bad_face_corner(corner: &str, seen: usize, vertex_count: usize) -> Option<String> {
    let fields: Vec<&str> = corner.split('/').collect();
    if fields.len() > 3 {
        return Some(format!("face corner `{corner}` has more than v/vt/vn"));
    }
    if let Some(bad) = fields.iter().find(|f| !f.is_empty() && f.parse::<isize>().is_err()) {
        return Some(format!("`{bad}` in face corner `{corner}` is not an index"));
    }
    if fields[0].is_empty() {
        return Some(format!("face corner `{corner}` has no vertex index"));
    }
    let v: isize = fields[0].parse().ok()?;
    if v == 0 {
        return Some("a face uses vertex index 0; OBJ indices start at 1".into());
    }
    if v < 0 && (seen as isize + v) < 0 {
        return Some(format!("relative vertex index {v} reaches before the first vertex ({seen} defined so far)"));
    }
    if v > 0 && v as usize > vertex_count {
        return Some(format!("a face uses vertex {v} but the file has {vertex_count} vertices"));
    }
    None
}
