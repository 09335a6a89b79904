//! Reading TOML configs: one-line errors naming file, line and key.

use std::path::Path;

use crate::error::{ExperimentError, Result};

/// Reads the TOML file `path` into `T`. An error names the file, the line
/// (quoting it, since the line names the key) and what was expected.
///
/// ```
/// #[derive(serde::Deserialize)]
/// #[serde(deny_unknown_fields)]
/// struct C { runs: usize }
/// let p = std::env::temp_dir().join(format!("ipp-doc-{}.toml", std::process::id()));
/// std::fs::write(&p, "runs = -1\n").unwrap();
/// let e = ipp_experiment::read_toml::<C>(&p).err().unwrap().to_string();
/// assert!(e.contains(":1 `runs = -1`"), "{e}");
/// std::fs::remove_file(&p).unwrap();
/// ```
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = ipp_atomic::read_text(path, ipp_atomic::MAX_SMALL_FILE)
        .map_err(|e| ExperimentError::input(path, format!("cannot read: {e}")))?;
    parse_toml(&text, path)
}

/// [`read_toml`] on text already read from `path`. The failing line is
/// quoted only from a `.toml` file: another file given by mistake (`--config
/// /etc/passwd`) is not echoed.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    let is_toml = path.extension().is_some_and(|e| e == "toml");
    toml::from_str(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
            .unwrap_or(0);
        // The line itself names the field (`backend = "cuda"`).
        let shown = match line
            .checked_sub(1)
            .and_then(|i| text.lines().nth(i))
            .map(str::trim)
        {
            Some(l) if !l.is_empty() && is_toml => {
                format!(" `{}`", l.chars().take(60).collect::<String>())
            }
            _ => String::new(),
        };
        let msg = e.message().replace('\n', " ");
        let hint = if is_toml {
            ""
        } else {
            " (expected a TOML config, a .toml file)"
        };
        ExperimentError::Input(format!(
            "{}:{line}{shown}: {}{hint}",
            path.display(),
            msg.trim()
        ))
    })
}
