//! A run folder's own files beside its checkpoints: the configuration it was started with
//! (`config.json`) and the metrics log (`metrics.jsonl`).

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use super::driver::RecordKind;

use crate::{CheckpointProblem, Error, Result};

/// The run's configuration record, in the run folder.
pub const CONFIG_FILE: &str = "config.json";
/// The run's metrics log, in the run folder.
pub const METRICS_FILE: &str = "metrics.jsonl";

/// Records `config` in `run_dir/config.json`, or checks that a resumed run has the same one.
///
/// A run started with another configuration is an error that names every differing field
/// (`model.channels: [8, 16] vs [4, 8]`): its checkpoints would not load, or would train
/// something else than asked.
pub fn record_config<C: Serialize>(run_dir: &Path, config: &C) -> Result<()> {
    record_config_allowing(run_dir, config, &[])
}

/// [`record_config`], where the top-level fields named in `may_change` may differ from the
/// recorded ones: `config.json` is then rewritten with the requested values.
///
/// # Errors
/// [`Error::Checkpoint`] with [`CheckpointProblem::Foreign`] naming every other differing field.
pub fn record_config_allowing<C: Serialize>(run_dir: &Path, config: &C, may_change: &[&str]) -> Result<()> {
    let path = run_dir.join(CONFIG_FILE);
    let wanted = serde_json::to_value(config).map_err(|e| Error::serialization("the run configuration", e))?;
    match std::fs::read(&path) {
        Ok(bytes) => {
            let found: Value = serde_json::from_slice(&bytes)
                .map_err(|e| Error::format(&path, format!("not a run configuration: {e}")))?;
            let mut diffs = Vec::new();
            differences("", &found, &wanted, &mut diffs);
            let (allowed, foreign): (Vec<String>, Vec<String>) =
                diffs.into_iter().partition(|d| may_change.iter().any(|f| d.starts_with(&format!("{f}: "))));
            if !foreign.is_empty() {
                let problem = CheckpointProblem::Foreign(foreign.join("; "));
                return Err(Error::Checkpoint { path, problem });
            }
            if allowed.is_empty() { Ok(()) } else { crate::io::write_json(&path, &wanted, "the run configuration") }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            crate::io::write_json(&path, &wanted, "the run configuration")
        }
        Err(e) => Err(Error::io(&path, e)),
    }
}

fn differences(at: &str, found: &Value, wanted: &Value, out: &mut Vec<String>) {
    match (found, wanted) {
        // serde_json's default float parsing may land one ulp off the value that was written.
        (Value::Number(a), Value::Number(b))
            if a.as_f64().zip(b.as_f64()).is_some_and(|(a, b)| (a - b).abs() <= 1e-12 * a.abs().max(b.abs())) => {}
        (Value::Object(f), Value::Object(w)) => {
            let mut keys: Vec<&String> = f.keys().chain(w.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let path = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
                match (f.get(k), w.get(k)) {
                    (Some(a), Some(b)) => differences(&path, a, b, out),
                    // An optional field added after the run was recorded, left unset.
                    (None, Some(Value::Null)) => {}
                    (Some(a), None) => out.push(format!("{path}: {a} vs absent")),
                    (None, Some(b)) => out.push(format!("{path}: absent vs {b}")),
                    (None, None) => {}
                }
            }
        }
        (a, b) if a != b => out.push(format!("{}: {a} vs {b}", if at.is_empty() { "(root)" } else { at })),
        _ => {}
    }
}

/// The append-only metrics log of a run, one JSON object per line, each with a `step`.
#[derive(Debug, Clone)]
pub struct MetricsLog {
    path: PathBuf,
}

impl MetricsLog {
    /// Opens `run_dir/metrics.jsonl` for a run that continues after `resumed_step` (0 for a new run):
    /// lines from after that step, written by a run that went on past its last checkpoint, are
    /// dropped so that the log tells one consistent story.
    pub fn open(run_dir: &Path, resumed_step: u64) -> Result<Self> {
        let path = run_dir.join(METRICS_FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(Error::io(&path, e)),
        };
        let kept: Vec<&str> = text
            .lines()
            .filter(|l| {
                let step = serde_json::from_str::<Value>(l).ok().and_then(|v| v.get("step")?.as_u64());
                step.is_some_and(|s| s <= resumed_step)
            })
            .collect();
        let mut body = kept.join("\n");
        if !body.is_empty() {
            body.push('\n');
        }
        crate::io::write_atomic_bytes(&path, body.as_bytes())?;
        Ok(MetricsLog { path })
    }

    /// The log's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The records of `run_dir/metrics.jsonl` as the task's types: `F` the figures of a `train`
    /// record ([`DeformFigures`](super::deformnet::DeformFigures), ...), `V` its validation. A
    /// torn last line (a run killed while appending) is left out.
    ///
    /// # Errors
    /// A missing or unreadable log, or a complete line that is not such a record.
    pub fn read<F: DeserializeOwned, V: DeserializeOwned>(run_dir: &Path) -> Result<Vec<MetricsRecord<F, V>>> {
        let path = run_dir.join(METRICS_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let lines: Vec<&str> = text.lines().collect();
        let mut records = Vec::with_capacity(lines.len());
        for (i, line) in lines.iter().enumerate() {
            match parse_record(line) {
                Ok(r) => records.push(r),
                Err(_) if i + 1 == lines.len() && !text.ends_with('\n') => {}
                Err(e) => return Err(Error::format(&path, format!("line {}: {e}", i + 1))),
            }
        }
        Ok(records)
    }

    /// Appends one record (an object with a `step` field).
    pub fn append<R: Serialize>(&self, record: &R) -> Result<()> {
        let line = serde_json::to_string(record).map_err(|e| Error::serialization("a metrics record", e))?;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(&self.path)
            .map_err(|e| Error::io(&self.path, e))?;
        writeln!(f, "{line}").map_err(|e| Error::io(&self.path, e))
    }
}

/// One record of a run's metrics log, read back ([`MetricsLog::read`]).
#[derive(Debug, Clone, PartialEq)]
pub enum MetricsRecord<F, V> {
    /// The mean figures of the steps up to `step` since the record before.
    Train {
        /// Steps done at the record.
        step: u64,
        /// The mean step figures.
        figures: F,
        /// The learning rate of the record's last step.
        learning_rate: f64,
        /// Training speed over the record's steps (0 in records that lack it).
        steps_per_second: f64,
    },
    /// One validation pass after `step` steps.
    Validation {
        /// Steps done at the validation.
        step: u64,
        /// The validation's figures.
        validation: V,
    },
}

fn parse_record<F: DeserializeOwned, V: DeserializeOwned>(line: &str) -> serde_json::Result<MetricsRecord<F, V>> {
    #[derive(serde::Deserialize)]
    struct Head {
        step: u64,
        kind: RecordKind,
        #[serde(default)]
        learning_rate: f64,
        #[serde(default)]
        steps_per_second: f64,
    }
    let value: Value = serde_json::from_str(line)?;
    let head: Head = serde_json::from_value(value.clone())?;
    Ok(match head.kind {
        RecordKind::Train => MetricsRecord::Train {
            step: head.step,
            figures: serde_json::from_value(value)?,
            learning_rate: head.learning_rate,
            steps_per_second: head.steps_per_second,
        },
        RecordKind::Validation => {
            MetricsRecord::Validation { step: head.step, validation: serde_json::from_value(value)? }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Cfg {
        lr: f64,
        model: Inner,
    }
    #[derive(Serialize)]
    struct Inner {
        channels: Vec<u32>,
        skips: bool,
    }

    #[test]
    fn config_mismatch_names_each_differing_field() {
        let dir = tempfile::tempdir().unwrap();
        let a = Cfg { lr: 5e-4, model: Inner { channels: vec![8, 16], skips: true } };
        record_config(dir.path(), &a).unwrap();
        record_config(dir.path(), &a).unwrap();
        let b = Cfg { lr: 5e-4, model: Inner { channels: vec![4, 8], skips: false } };
        let e = record_config(dir.path(), &b).unwrap_err().to_string();
        assert!(e.contains("config.json"), "{e}");
        assert!(e.contains("model.channels: [8,16] vs [4,8]"), "{e}");
        assert!(e.contains("model.skips: true vs false"), "{e}");
        assert!(!e.contains("lr"), "{e}");
    }

    #[test]
    fn resumed_log_drops_lines_after_the_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let log = MetricsLog::open(dir.path(), 0).unwrap();
        for step in [10u64, 20, 30] {
            log.append(&serde_json::json!({"step": step, "loss": 1.0 / step as f64})).unwrap();
        }
        let log = MetricsLog::open(dir.path(), 20).unwrap();
        log.append(&serde_json::json!({"step": 30, "loss": 0.5})).unwrap();
        let text = std::fs::read_to_string(log.path()).unwrap();
        let steps: Vec<u64> =
            text.lines().map(|l| serde_json::from_str::<Value>(l).unwrap()["step"].as_u64().unwrap()).collect();
        assert_eq!(steps, [10, 20, 30]);
        assert!(
            text.ends_with("\"loss\":0.5,\"step\":30}\n") || text.ends_with("\"step\":30,\"loss\":0.5}\n"),
            "{text}"
        );
    }

    #[test]
    fn records_read_back_typed_and_a_torn_last_line_is_left_out() {
        #[derive(Debug, PartialEq, serde::Deserialize)]
        struct Fig {
            loss: f64,
        }
        #[derive(Debug, PartialEq, serde::Deserialize)]
        struct Val {
            chamfer: f64,
        }
        let dir = tempfile::tempdir().unwrap();
        let text = concat!(
            r#"{"step":2,"kind":"train","loss":0.5,"learning_rate":0.1,"steps_per_second":3.0}"#,
            "\n",
            r#"{"step":2,"kind":"validation","chamfer":0.25,"items":4}"#,
            "\n",
            r#"{"step":4,"kind":"tra"#
        );
        std::fs::write(dir.path().join(METRICS_FILE), text).unwrap();
        let records = MetricsLog::read::<Fig, Val>(dir.path()).unwrap();
        assert_eq!(
            records,
            [
                MetricsRecord::Train { step: 2, figures: Fig { loss: 0.5 }, learning_rate: 0.1, steps_per_second: 3.0 },
                MetricsRecord::Validation { step: 2, validation: Val { chamfer: 0.25 } },
            ]
        );
        std::fs::write(dir.path().join(METRICS_FILE), "{\"step\":1}\n{\"step\":2,\"kind\":\"train\"}\n").unwrap();
        let e = MetricsLog::read::<Fig, Val>(dir.path()).unwrap_err().to_string();
        assert!(e.contains("metrics.jsonl") && e.contains("line 1"), "{e}");
    }
}
