//! The two helpers every readerlab crate shares, each written once: a file write that a crash
//! (or a killed run) can never leave half done, and the rule by which a multi-line error message
//! (TOML and URDF parsers quote the offending line) is folded onto one line for the first screen.

use std::io::Write;
use std::path::Path;

/// Write `bytes` to `path` through a temporary file in the same folder, flushed to the disk, then
/// renamed over `path`. A rename within a folder is atomic, so a reader — or a run killed at any
/// moment, or a power cut — sees the old file or the new one, never a part of either.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let temporary = dir.join(format!(".{name}.partial-{}", std::process::id()));
    let written = (|| {
        let mut file = std::fs::File::create(&temporary)?;
        file.write_all(bytes)?;
        file.sync_all()
    })();
    if let Err(e) = written {
        // A full disk must not also leave a stray temporary beside the file.
        let _ = std::fs::remove_file(&temporary);
        return Err(e);
    }
    std::fs::rename(&temporary, path)
}

/// `message` on one line: its lines trimmed and joined by spaces, leaving out blank lines and the
/// parsers' underline rows (`|`, `^`).
pub fn one_line(message: &str) -> String {
    let keep = |l: &&str| !l.is_empty() && !l.chars().all(|c| c == '|' || c == '^' || c.is_whitespace());
    message.lines().map(str::trim).filter(keep).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parser_messages_fold_onto_one_line() {
        let toml = "TOML parse error at line 3, column 9\n  |\n3 | gamma = \"high\"\n  |         ^^^^^^\ninvalid type: string \"high\", expected f64\n";
        assert_eq!(one_line(toml), "TOML parse error at line 3, column 9 3 | gamma = \"high\" invalid type: string \"high\", expected f64");
        assert_eq!(one_line("already one line"), "already one line");
    }

    #[test]
    fn an_atomic_write_replaces_the_file_and_leaves_nothing_beside_it() {
        let dir = std::env::temp_dir().join(format!("readerlab-io-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("state.json");
        write_atomic(&path, b"old").unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary is left behind");
        // A folder that does not exist: an error, and nothing written.
        assert!(write_atomic(&dir.join("missing/state.json"), b"x").is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
