//! `mocapdb generate`: a synthetic labelled take.

use super::CliError;
use mocapdb::formats;
use mocapdb::synthetic::{self, Action, Take};
use std::path::Path;

pub fn run(
    output: &Path,
    seconds: f64,
    seed: u64,
    fps: f64,
    actions: &[String],
    labels: Option<&Path>,
) -> Result<(), CliError> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 86_400.0) {
        return Err(CliError::Message(format!(
            "--seconds must be in (0, 86400], got {seconds}"
        )));
    }
    if !(fps.is_finite() && (1.0..=1000.0).contains(&fps)) {
        return Err(CliError::Message(format!(
            "--fps must be in [1, 1000], got {fps}"
        )));
    }
    let actions = actions
        .iter()
        .map(|a| {
            Action::parse(a.trim()).ok_or_else(|| {
                let all: Vec<&str> = Action::ALL.iter().map(|a| a.name()).collect();
                CliError::Message(format!(
                    "unknown action '{a}'; choose from {}",
                    all.join(", ")
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let name = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "synthetic".into());
    let take = synthetic::generate(&synthetic::Config {
        seconds,
        seed,
        fps,
        actions,
        name,
        ..Default::default()
    });
    formats::write_bvh(&take.motion, output)?;
    println!(
        "wrote {} ({} frames at {} fps, {} labelled action instances)",
        output.display(),
        take.motion.frame_count(),
        fps,
        take.labels.len()
    );
    if let Some(path) = labels {
        write_labels(&take, path)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// The labels file: `{"motion", "fps", "frames", "labels": [{"action", "start", "end"}]}`,
/// frame ranges half-open.
pub fn labels_json(take: &Take) -> serde_json::Value {
    serde_json::json!({
        "motion": take.motion.name(),
        "fps": take.motion.fps(),
        "frames": take.motion.frame_count(),
        "labels": take.labels,
    })
}

fn write_labels(take: &Take, path: &Path) -> Result<(), CliError> {
    let text = serde_json::to_string_pretty(&labels_json(take))
        .map_err(|e| CliError::Message(e.to_string()))?;
    std::fs::write(path, text + "\n")
        .map_err(|e| CliError::Message(format!("{}: {e}", path.display())))
}
