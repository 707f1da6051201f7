//! Writing sets in the v3.0 layout: recording episode by episode, in bulk, merging, converting.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use readerlab_tasks::Trajectory;

use crate::reader::{metadata_files, numbered};
use crate::stats::{self, FeatureStats};
use crate::{
    CHUNK_SIZE, CODEBASE_VERSION, DATA_FILES_SIZE_IN_MB, DATA_PATH, Dataset, DatasetError, EpisodeMeta, Header, Info, LEGACY_CODEBASE_VERSION, data, data_file,
    episodes_file, error, next_file, output_error, v30,
};

/// When a data or episode-metadata file is closed and the next one begun (LeRobot's
/// `chunks_size` and `data_files_size_in_mb`, kept in the set's `info.json`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FileLimits {
    /// Files per `chunk-NNN` folder.
    pub chunks_size: usize,
    /// A file is closed before adding an episode would bring it to this size (uncompressed).
    pub data_files_size_in_mb: f64,
}

impl Default for FileLimits {
    fn default() -> FileLimits {
        FileLimits { chunks_size: CHUNK_SIZE, data_files_size_in_mb: DATA_FILES_SIZE_IN_MB }
    }
}

/// The file episodes are being added to.
#[derive(Clone, Copy, Debug)]
struct OpenFile {
    at: (usize, usize),
    /// Its first episode.
    first: usize,
    /// Its size so far, uncompressed.
    bytes: f64,
    /// Holds episodes not yet on disk.
    dirty: bool,
}

/// Adds episodes to a set. Each [`append`](DatasetWriter::append) is one commit: the data file
/// the episode went into is rewritten whole (atomically, with the episodes it already held,
/// whose encoded row groups are copied), then its episode-metadata file, `meta/stats.json`, and
/// `meta/info.json` last, whose `total_episodes` makes the episode part of the set. So a session
/// of N episodes writes on the order of N² / 2 episodes' bytes: nothing for the tens a person
/// records, and bulk writes ([`extend`](DatasetWriter::extend)) commit once.
///
/// Files follow LeRobot's rule: an episode goes whole into the current data file unless that
/// file's size plus the episode's would reach `data_files_size_in_mb`, in which case the next
/// file is begun (`file-001`, ..., then `chunk-001/file-000` after `chunks_size` files). Sizes
/// are counted uncompressed, as LeRobot's v2.1 → v3.0 converter does (its recorder projects
/// the compressed size instead): so a set splits into the same files whether it was recorded
/// episode by episode or written in bulk, and no file passes the limit unless a single episode
/// does (a file always takes its first). Episode metadata rolls over by the same rule.
///
/// Continuing a set on disk ([`append_to`](DatasetWriter::append_to), a later recording
/// session) keeps adding to its last data and metadata files, rewriting each atomically with
/// its committed episodes (re-encoded from the data read, byte for byte as they were) and the
/// new ones, where LeRobot would begin new files: every commit rewrites its file anyway, and
/// this drops whatever rows an interrupted commit left beyond `total_episodes` in them. The
/// first write also removes the files such a commit left beyond the committed ones.
pub struct DatasetWriter {
    dir: PathBuf,
    info: Info,
    description: String,
    limits: FileLimits,
    episodes: Vec<EpisodeMeta>,
    stats: Vec<Vec<FeatureStats>>,
    /// Per episode: (chunk, file) of its data file and of its metadata file, and its first index.
    data_at: Vec<(usize, usize)>,
    meta_at: Vec<(usize, usize)>,
    from: Vec<usize>,
    /// The episodes of the current data file, encoded.
    batches: Vec<data::Encoded>,
    data: Option<OpenFile>,
    meta: Option<OpenFile>,
    /// Where the last files were, so the next ones follow them.
    last_data: Option<(usize, usize)>,
    last_meta: Option<(usize, usize)>,
    /// The episodes committed before this session (their files are kept).
    committed: usize,
    cleaned: bool,
}

impl DatasetWriter {
    /// Start a new, empty set in `dir` (created; it must not hold a set already).
    pub fn create(dir: &Path, header: &Header) -> Result<DatasetWriter, DatasetError> {
        DatasetWriter::create_with(dir, header, FileLimits::default())
    }

    /// [`create`](DatasetWriter::create) with other file limits than LeRobot's defaults.
    pub fn create_with(dir: &Path, header: &Header, limits: FileLimits) -> Result<DatasetWriter, DatasetError> {
        let info_path = dir.join("meta/info.json");
        if info_path.exists() {
            return Err(error(&info_path, "a demonstration set is already there (choose another --out, or --append to it)"));
        }
        if limits.chunks_size == 0 || !(limits.data_files_size_in_mb > 0.0 && limits.data_files_size_in_mb.is_finite()) {
            return Err(error(dir, format!("file limits {limits:?}: expected at least one file per chunk and a positive size")));
        }
        let writer = DatasetWriter {
            dir: dir.to_path_buf(),
            info: header.info(limits),
            description: header.description.clone(),
            limits,
            episodes: Vec::new(),
            stats: Vec::new(),
            data_at: Vec::new(),
            meta_at: Vec::new(),
            from: Vec::new(),
            batches: Vec::new(),
            data: None,
            meta: None,
            last_data: None,
            last_meta: None,
            committed: 0,
            cleaned: false,
        };
        // A creation killed before its first `info.json` leaves only temporaries.
        remove_temporaries(dir)?;
        let meta = dir.join("meta");
        std::fs::create_dir_all(&meta).map_err(|e| output_error(&meta, format!("cannot create: {e}")))?;
        let tasks = meta.join("tasks.parquet");
        let bytes = v30::encode_tasks(std::slice::from_ref(&writer.description)).map_err(|e| error(&tasks, e))?;
        writer.write(&tasks, &bytes)?;
        writer.write_meta()?;
        Ok(writer)
    }

    /// Continue a v3.0 set on disk: new episodes are numbered after its last, in new files.
    pub fn append_to(dir: &Path) -> Result<DatasetWriter, DatasetError> {
        let set = Dataset::open(dir)?;
        if set.layout() == LEGACY_CODEBASE_VERSION {
            return Err(error(
                dir,
                format!(
                    "is a LeRobot {LEGACY_CODEBASE_VERSION} set: convert it first (`readerlab demos convert {} --out NEW`), then append to the new set",
                    dir.display()
                ),
            ));
        }
        if set.info.data_path != DATA_PATH {
            return Err(error(
                &dir.join("meta/info.json"),
                format!("data_path is `{}`: readerlab appends only to sets with `{DATA_PATH}`", set.info.data_path),
            ));
        }
        let limits = FileLimits { chunks_size: set.info.chunks_size, data_files_size_in_mb: set.info.data_files_size_in_mb.unwrap_or(DATA_FILES_SIZE_IN_MB) };
        if !(limits.data_files_size_in_mb > 0.0 && limits.data_files_size_in_mb.is_finite()) {
            return Err(error(&dir.join("meta/info.json"), format!("data_files_size_in_mb is {}, expected a positive size", limits.data_files_size_in_mb)));
        }
        // Every episode is read: the set is checked whole before anything is added, the
        // statistics of the old episodes are recomputed exactly as they were written, and the
        // episodes of the last data file are at hand to write it again with the new ones.
        let trajectories = set.trajectories(None)?;
        let stored = set.stored().to_vec();
        let period = set.info.readerlab.control_period;
        let description = set.tasks[0].clone();
        let stats: Vec<Vec<FeatureStats>> =
            trajectories.iter().zip(&stored).enumerate().map(|(i, (t, s))| stats::episode(t, i, s.first_index, period)).collect();
        let n = set.len();
        let mut writer = DatasetWriter {
            dir: dir.to_path_buf(),
            description,
            limits,
            data_at: stored.iter().map(|s| s.data).collect(),
            meta_at: stored.iter().map(|s| s.meta_at).collect(),
            from: stored.iter().map(|s| s.first_index).collect(),
            batches: Vec::new(),
            data: None,
            meta: None,
            last_data: stored.last().map(|s| s.data),
            last_meta: stored.last().map(|s| s.meta_at),
            committed: n,
            cleaned: false,
            stats,
            episodes: set.episodes,
            info: set.info,
        };
        // The last files stay open: the next commit rewrites them with the new episodes (and
        // without rows an interrupted commit may have left in them beyond the committed ones).
        if let (Some(data_at), Some(meta_at)) = (writer.last_data, writer.last_meta) {
            let (obs, act) = set_sizes(&writer.info);
            let first = writer.data_at.iter().position(|&at| at == data_at).unwrap_or(n);
            let mut bytes = 0.0;
            for (i, t) in trajectories.iter().enumerate().skip(first) {
                let batch = data::episode_batch(t, i as i64, writer.from[i] as i64, period).map_err(|e| error(dir, e))?;
                writer.batches.push(data::encode_episode(&batch).map_err(|e| error(dir, e))?);
                bytes += (data::frame_bytes(obs, act) * t.len()) as f64;
            }
            writer.data = Some(OpenFile { at: data_at, first, bytes, dirty: true });
            let first = writer.meta_at.iter().position(|&at| at == meta_at).unwrap_or(n);
            let bytes = (first..n).map(|i| meta_row_bytes(&writer.stats[i], &writer.description)).sum();
            writer.meta = Some(OpenFile { at: meta_at, first, bytes, dirty: true });
        }
        Ok(writer)
    }

    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    pub fn info(&self) -> &Info {
        &self.info
    }

    /// Add one episode and commit it.
    pub fn append(&mut self, trajectory: &Trajectory, seed: Option<u64>) -> Result<(), DatasetError> {
        self.add(trajectory, seed)?;
        self.commit()
    }

    /// Add many episodes, then commit once (a set written in bulk).
    pub fn extend<'a>(&mut self, episodes: impl IntoIterator<Item = (&'a Trajectory, Option<u64>)>) -> Result<(), DatasetError> {
        for (trajectory, seed) in episodes {
            self.add(trajectory, seed)?;
        }
        self.commit()
    }

    fn write(&self, path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
        if let Some(folder) = path.parent() {
            std::fs::create_dir_all(folder).map_err(|e| output_error(folder, format!("cannot create: {e}")))?;
        }
        readerlab_io::write_atomic(path, bytes).map_err(|e| output_error(path, format!("cannot write: {e}")))
    }

    fn limit_bytes(&self) -> f64 {
        self.limits.data_files_size_in_mb * 1024.0 * 1024.0
    }

    /// The file the next episode of `bytes` goes into: the open one, or the one after it when
    /// it would reach the limit (an empty file takes any episode).
    fn place(&self, open: Option<OpenFile>, last: Option<(usize, usize)>, bytes: f64) -> (bool, (usize, usize)) {
        match open {
            Some(f) if f.bytes + bytes < self.limit_bytes() => (false, f.at),
            Some(f) => (true, next_file(f.at, self.limits.chunks_size)),
            None => (true, last.map_or((0, 0), |at| next_file(at, self.limits.chunks_size))),
        }
    }

    /// Remove what an interrupted commit left in the set: the files no committed episode is in,
    /// and the temporaries of writes killed between their creation and their rename. The
    /// first episode added does this too; a session that adds none (a finished recording run
    /// again) calls it to leave the set as an uninterrupted one.
    pub fn tidy(&mut self) -> Result<(), DatasetError> {
        if !self.cleaned {
            self.remove_uncommitted()?;
            remove_temporaries(&self.dir)?;
            self.cleaned = true;
        }
        Ok(())
    }

    fn add(&mut self, trajectory: &Trajectory, seed: Option<u64>) -> Result<(), DatasetError> {
        self.tidy()?;
        let index = self.episodes.len();
        let (obs, act) = set_sizes(&self.info);
        if trajectory.observation_size != obs || trajectory.action_size != act {
            return Err(error(
                &self.dir,
                format!(
                    "episode {index} has observations of size {} and actions of size {}, the set {obs} and {act}",
                    trajectory.observation_size, trajectory.action_size
                ),
            ));
        }
        if trajectory.is_empty() {
            return Err(error(&self.dir, format!("episode {index}: an episode needs at least one step")));
        }
        let first_index = self.info.total_frames;
        let period = self.info.readerlab.control_period;
        let batch = data::episode_batch(trajectory, index as i64, first_index as i64, period)
            .and_then(|b| data::encode_episode(&b))
            .map_err(|e| error(&self.dir, e))?;

        let data_bytes = (data::frame_bytes(obs, act) * trajectory.len()) as f64;
        let (new, at) = self.place(self.data, self.last_data, data_bytes);
        if new {
            self.flush_data(true)?;
            self.data = Some(OpenFile { at, first: index, bytes: 0.0, dirty: false });
            self.last_data = Some(at);
        }
        self.batches.push(batch);
        let file = self.data.as_mut().expect("a data file is open");
        file.bytes += data_bytes;
        file.dirty = true;

        let episode_stats = stats::episode(trajectory, index, first_index, period);
        let meta_bytes = meta_row_bytes(&episode_stats, &self.description);
        let (new, at) = self.place(self.meta, self.last_meta, meta_bytes);
        if new {
            self.flush_meta()?;
            self.meta = Some(OpenFile { at, first: index, bytes: 0.0, dirty: false });
            self.last_meta = Some(at);
        }
        let file = self.meta.as_mut().expect("a metadata file is open");
        file.bytes += meta_bytes;
        file.dirty = true;

        self.episodes.push(EpisodeMeta {
            episode_index: index,
            tasks: vec![self.description.clone()],
            length: trajectory.len(),
            episode_return: trajectory.episode_return(),
            success: trajectory.success(),
            stage: trajectory.final_info.stage,
            terminated: trajectory.terminated,
            truncated: trajectory.truncated,
            seed,
        });
        self.stats.push(episode_stats);
        self.data_at.push(self.data.expect("open").at);
        self.meta_at.push(self.meta.expect("open").at);
        self.from.push(first_index);
        self.info.total_episodes = self.episodes.len();
        self.info.total_frames += trajectory.len();
        self.info.splits = BTreeMap::from([("train".to_string(), format!("0:{}", self.episodes.len()))]);
        Ok(())
    }

    /// Write the open data file if it holds episodes not on disk yet; `close` it to begin another.
    fn flush_data(&mut self, close: bool) -> Result<(), DatasetError> {
        if let Some(file) = self.data.as_mut().filter(|f| f.dirty) {
            file.dirty = false;
            let path = self.dir.join(data_file(file.at.0, file.at.1));
            let bytes = data::assemble(&self.batches).map_err(|e| error(&path, e))?;
            self.write(&path, &bytes)?;
        }
        if close {
            self.batches.clear();
        }
        Ok(())
    }

    fn flush_meta(&mut self) -> Result<(), DatasetError> {
        let Some(file) = self.meta.as_mut().filter(|f| f.dirty) else { return Ok(()) };
        file.dirty = false;
        let (at, first) = (file.at, file.first);
        let rows: Vec<v30::Row> = (first..self.episodes.len())
            .map(|i| v30::Row { meta: &self.episodes[i], data: self.data_at[i], from: self.from[i], at, stats: &self.stats[i] })
            .collect();
        let path = self.dir.join(episodes_file(at.0, at.1));
        let bytes = v30::encode_episodes(&rows).map_err(|e| error(&path, e))?;
        self.write(&path, &bytes)
    }

    /// Make the added episodes part of the set: their files, the statistics, `info.json` last.
    fn commit(&mut self) -> Result<(), DatasetError> {
        self.flush_data(false)?;
        self.flush_meta()?;
        self.write_meta()
    }

    fn write_meta(&self) -> Result<(), DatasetError> {
        let meta = self.dir.join("meta");
        let path = meta.join("stats.json");
        let text = serde_json::to_string_pretty(&stats::to_json(&stats::aggregate(&self.stats))).expect("statistics serialize") + "\n";
        self.write(&path, text.as_bytes())?;
        let path = meta.join("info.json");
        let text = serde_json::to_string_pretty(&self.info).expect("info serializes") + "\n";
        self.write(&path, text.as_bytes())
    }

    /// Remove the data and metadata files no committed episode is in: what a commit that was
    /// interrupted before its `info.json` left (LeRobot would read them as part of the set).
    fn remove_uncommitted(&self) -> Result<(), DatasetError> {
        let keep_data: BTreeSet<(usize, usize)> = self.data_at[..self.committed].iter().copied().collect();
        let keep_meta: BTreeSet<(usize, usize)> = self.meta_at[..self.committed].iter().copied().collect();
        let folder = self.dir.join("meta/episodes");
        if folder.is_dir() {
            for (at, name) in metadata_files(&folder)? {
                if !keep_meta.contains(&at) {
                    remove(&self.dir.join(name))?;
                }
            }
        }
        let Ok(chunks) = std::fs::read_dir(self.dir.join("data")) else { return Ok(()) };
        for chunk in chunks.flatten() {
            let Some(c) = chunk.file_name().to_str().and_then(|n| numbered(n, "chunk-", "")) else { continue };
            let Ok(files) = std::fs::read_dir(chunk.path()) else { continue };
            for file in files.flatten() {
                if let Some(f) = file.file_name().to_str().and_then(|n| numbered(n, "file-", ".parquet"))
                    && !keep_data.contains(&(c, f))
                {
                    remove(&file.path())?;
                }
            }
        }
        Ok(())
    }
}

fn set_sizes(info: &Info) -> (usize, usize) {
    (info.features["observation.state"].shape[0], info.features["action"].shape[0])
}

/// A metadata row's size, uncompressed: its numbers (the statistics and a dozen columns) and
/// the task's words.
fn meta_row_bytes(stats: &[FeatureStats], description: &str) -> f64 {
    let numbers: usize = stats.iter().map(|s| 9 * s.mean.len() + 1).sum::<usize>() + 16;
    (8 * numbers + description.len()) as f64
}

/// Remove the temporaries `readerlab_io::write_atomic` names `.NAME.partial-PID` from the set's
/// folders, but this process's own: a write killed between creating one and renaming it leaves
/// it behind, and nothing else would ever remove it.
fn remove_temporaries(dir: &Path) -> Result<(), DatasetError> {
    let own = format!(".partial-{}", std::process::id());
    let temporary = |name: &str| {
        name.starts_with('.')
            && !name.ends_with(&own)
            && name.rsplit_once(".partial-").is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
    };
    let mut folders = vec![dir.join("meta")];
    for parent in [dir.join("meta/episodes"), dir.join("data")] {
        folders.push(parent.clone());
        if let Ok(chunks) = std::fs::read_dir(&parent) {
            folders.extend(chunks.flatten().filter(|c| c.file_name().to_str().is_some_and(|n| numbered(n, "chunk-", "").is_some())).map(|c| c.path()));
        }
    }
    for folder in folders {
        let Ok(entries) = std::fs::read_dir(&folder) else { continue };
        for entry in entries.flatten() {
            if entry.file_name().to_str().is_some_and(temporary) && entry.file_type().is_ok_and(|t| t.is_file()) {
                remove(&entry.path())?;
            }
        }
    }
    Ok(())
}

fn remove(path: &Path) -> Result<(), DatasetError> {
    std::fs::remove_file(path).map_err(|e| error(path, format!("cannot remove this file of an interrupted commit: {e}")))
}

/// Write a whole set at once (scripted sets, bundles).
pub fn write_set(dir: &Path, header: &Header, episodes: &[Trajectory], seeds: &[Option<u64>]) -> Result<(), DatasetError> {
    let mut writer = DatasetWriter::create(dir, header)?;
    writer.extend(episodes.iter().zip(seeds.iter().copied()))
}

/// Write the episodes of `a` then those of `b` into a new set `out` (renumbered). Both must have
/// the same task and features.
pub fn merge(a: &Dataset, b: &Dataset, out: &Path) -> Result<(), DatasetError> {
    let header = a.header()?;
    let differences = b.differences(&header.spec);
    if !differences.is_empty() {
        return Err(error(&b.dir, format!("cannot be merged with {}: {}", a.dir.display(), differences.join("; "))));
    }
    let mut header = header;
    header.source = if a.info.readerlab.source == b.info.readerlab.source { a.info.readerlab.source.clone() } else { "merged".into() };
    // Both sets are read whole first, as `convert` does.
    let episodes = [a.trajectories(None)?, b.trajectories(None)?];
    let mut writer = DatasetWriter::create(out, &header)?;
    for (set, trajectories) in [a, b].into_iter().zip(&episodes) {
        for (trajectory, meta) in trajectories.iter().zip(&set.episodes) {
            writer.add(trajectory, meta.seed)?;
        }
    }
    writer.commit()
}

/// Rewrite a v2.1 set as a new v3.0 set in `out`: the same episodes, bit for bit, with their
/// seeds, and the same task, scenario, source and seed in `info.readerlab`.
pub fn convert(set: &Dataset, out: &Path) -> Result<(), DatasetError> {
    if set.layout() == CODEBASE_VERSION {
        return Err(error(&set.dir, format!("is already a LeRobot {CODEBASE_VERSION} set: there is nothing to convert")));
    }
    if std::fs::read_dir(out).is_ok_and(|mut entries| entries.next().is_some()) {
        return Err(error(out, "is not empty: convert writes a new set and never overwrites one (choose another --out)"));
    }
    // Every episode is read, and so checked, before anything is written: a damaged set is
    // refused whole, naming its file and frame, rather than left half converted in `out`.
    let episodes = set.trajectories(None)?;
    let mut writer = DatasetWriter::create(out, &set.header()?)?;
    for (trajectory, meta) in episodes.iter().zip(&set.episodes) {
        writer.add(trajectory, meta.seed)?;
    }
    writer.commit()
}
