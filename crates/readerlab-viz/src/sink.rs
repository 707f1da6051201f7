//! Where a recording goes: an .rrd file (written under a temporary name in the same folder and
//! renamed when complete, so a reader never sees half a file under the final name), a viewer
//! started for the run, or a viewer already listening at a URL. Any combination.

use std::path::{Path, PathBuf};
use std::time::Duration;

use rerun::RecordingStream;
use rerun::sink::LogSink;

/// The viewer's default address (`rerun` listens there; `--connect` without a URL uses it).
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// How long finishing waits for a viewer to take the last data before giving up.
const VIEWER_FLUSH_TIMEOUT: Duration = Duration::from_secs(10);

/// What the command line asked for. Nothing asked for: no recording, no logging work at all.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    pub record: Option<PathBuf>,
    pub spawn: bool,
    pub connect: Option<String>,
}

impl Outputs {
    pub fn any(&self) -> bool {
        self.record.is_some() || self.spawn || self.connect.is_some()
    }
}

/// Why a recording could not be started or finished.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("--record {path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("--spawn: {0}")]
    Spawn(String),
    #[error("--connect {url}: {message}")]
    Connect { url: String, message: String },
    #[error("recording: {0}")]
    Stream(String),
    #[error("recording: the task cannot be built: {0}")]
    Task(String),
}

/// An open recording.
pub struct Recording {
    stream: RecordingStream,
    /// The temporary file being written and its final name.
    file: Option<(PathBuf, PathBuf)>,
    viewer: bool,
}

impl Recording {
    /// Open the outputs asked for, or `None` when none was.
    pub fn open(outputs: &Outputs, name: &str) -> Result<Option<Recording>, VizError> {
        if !outputs.any() {
            return Ok(None);
        }
        let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
        let mut file = None;
        if let Some(path) = &outputs.record {
            let temp = temporary_name(path)?;
            let sink = rerun::sink::FileSink::new(&temp).map_err(|e| VizError::File { path: path.clone(), message: e.to_string() })?;
            sinks.push(Box::new(sink));
            file = Some((temp, path.clone()));
        }
        if outputs.spawn {
            if !on_path("rerun") {
                return Err(VizError::Spawn(
                    "no `rerun` executable on PATH (install the viewer with `pip install rerun-sdk==0.36.3`, or use --record FILE.rrd)".into(),
                ));
            }
            let spawned = rerun::spawn(&rerun::SpawnOptions::default()).map_err(|e| VizError::Spawn(e.to_string()))?;
            sinks.push(grpc_sink(&format!("rerun+http://127.0.0.1:{}/proxy", spawned.port)).map_err(VizError::Spawn)?);
        }
        if let Some(url) = &outputs.connect {
            sinks.push(grpc_sink(url).map_err(|message| VizError::Connect { url: url.clone(), message })?);
        }
        let stream = rerun::RecordingStreamBuilder::new("readerlab")
            .recording_name(name)
            // The command line asked for it: the RERUN environment variable does not turn it off.
            .enabled(true)
            .set_sinks(sinks)
            .map_err(|e| VizError::Stream(e.to_string()))?;
        Ok(Some(Recording { stream, file, viewer: outputs.spawn || outputs.connect.is_some() }))
    }

    pub fn stream(&self) -> &RecordingStream {
        &self.stream
    }

    /// Flush everything, close the file and give it its final name.
    pub fn finish(mut self) -> Result<(), VizError> {
        let flushed = if self.viewer { self.stream.flush_with_timeout(VIEWER_FLUSH_TIMEOUT) } else { self.stream.flush_blocking() };
        // Dropping the last handle closes the file sink: its writer thread writes the footer
        // and is joined.
        drop(std::mem::replace(&mut self.stream, RecordingStream::disabled()));
        match (self.file.take(), flushed) {
            (Some((temp, path)), Ok(())) => {
                std::fs::rename(&temp, &path).map_err(|e| VizError::File { path, message: format!("cannot rename {} to it: {e}", temp.display()) })
            }
            (Some((temp, path)), Err(e)) => {
                let _ = std::fs::remove_file(temp);
                Err(VizError::File { path, message: format!("could not write the recording: {e}") })
            }
            (None, Ok(())) => Ok(()),
            (None, Err(e)) => Err(VizError::Stream(format!("the viewer did not take all data: {e}"))),
        }
    }
}

impl Drop for Recording {
    /// A recording abandoned before [`Recording::finish`] (the command failed before its run
    /// began) leaves no temporary file behind.
    fn drop(&mut self) {
        if let Some((temp, _)) = self.file.take() {
            drop(std::mem::replace(&mut self.stream, RecordingStream::disabled()));
            let _ = std::fs::remove_file(temp);
        }
    }
}

/// `DIR/.NAME.tmp-PID` beside `path`, after checking that the folder exists.
fn temporary_name(path: &Path) -> Result<PathBuf, VizError> {
    let bad = |message: String| VizError::File { path: path.to_path_buf(), message };
    let name = path.file_name().ok_or_else(|| bad("expected a file name such as run.rrd".into()))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(bad(format!("the folder {} does not exist", dir.display())));
    }
    if path.is_dir() {
        return Err(bad("is a folder; expected a file name such as run.rrd".into()));
    }
    Ok(dir.join(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id())))
}

fn grpc_sink(url: &str) -> Result<Box<dyn LogSink>, String> {
    let uri: rerun::external::re_uri::RedapUri = url.parse().map_err(|e| format!("not a viewer URL ({e}); expected e.g. {DEFAULT_CONNECT_URL}"))?;
    let rerun::external::re_uri::RedapUri::Proxy(proxy) = uri else {
        return Err(format!("not a viewer proxy URL; expected e.g. {DEFAULT_CONNECT_URL}"));
    };
    Ok(Box::new(rerun::sink::GrpcSink::new(proxy)))
}

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join(program).is_file()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("readerlab-viz-sink-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn nothing_asked_for_opens_nothing() {
        assert!(Recording::open(&Outputs::default(), "t").unwrap().is_none());
    }

    #[test]
    fn the_file_appears_under_its_name_only_when_finished() {
        let d = dir("finish");
        let path = d.join("a.rrd");
        let rec = Recording::open(&Outputs { record: Some(path.clone()), ..Outputs::default() }, "t").unwrap().unwrap();
        rec.stream().log("/x", &rerun::Scalars::single(1.0)).unwrap();
        assert!(!path.exists());
        assert_eq!(names(&d).len(), 1, "{:?}", names(&d));
        rec.finish().unwrap();
        assert_eq!(names(&d), ["a.rrd"]);
        assert!(std::fs::metadata(&path).unwrap().len() > 0);
    }

    #[test]
    fn an_abandoned_recording_leaves_nothing() {
        let d = dir("drop");
        let rec = Recording::open(&Outputs { record: Some(d.join("b.rrd")), ..Outputs::default() }, "t").unwrap().unwrap();
        rec.stream().log("/x", &rerun::Scalars::single(1.0)).unwrap();
        drop(rec);
        assert!(names(&d).is_empty(), "{:?}", names(&d));
    }

    #[test]
    fn bad_destinations_are_named() {
        let err = Recording::open(&Outputs { record: Some("/no/such/dir/c.rrd".into()), ..Outputs::default() }, "t").err().unwrap();
        assert_eq!(err.to_string(), "--record /no/such/dir/c.rrd: the folder /no/such/dir does not exist");
        let d = dir("bad");
        let err = Recording::open(&Outputs { record: Some(d.clone()), ..Outputs::default() }, "t").err().unwrap();
        assert!(err.to_string().contains("is a folder"), "{err}");
        let err = Recording::open(&Outputs { connect: Some("http//nope".into()), ..Outputs::default() }, "t").err().unwrap();
        assert!(err.to_string().starts_with("--connect http//nope: not a viewer"), "{err}");
    }
}
