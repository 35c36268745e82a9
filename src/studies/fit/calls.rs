//! The wall time of a fit over all its calls.
//!
//! A fit may take several calls on one output folder: shards of the grid, a call killed and
//! run again, the finishing call. Each call keeps a record of its own wall time,
//! `OUT/calls/<start>-<pid>-<shard>.json`, rewritten every [`HEARTBEAT`] while it runs and
//! once when it ends (also when it fails), so a killed call loses at most one heartbeat of
//! its time. The fit's total wall time is the sum over the records: the time of every call
//! on the folder, the repeated ones included. Concurrent shards add up, so on a cluster the
//! total is node time, not the time from the first start to the end.

use crate::io::atomic_write;
use crate::studies::StudyError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// How often a running call rewrites its record.
pub const HEARTBEAT: Duration = Duration::from_secs(1);

/// One call's record.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct CallRecord {
    /// The start, seconds since the Unix epoch.
    started_unix_seconds: f64,
    /// The wall time so far (seconds).
    wall_seconds: f64,
    /// `i/n` of a shard, `null` for a call on the whole fit.
    shard: Option<String>,
    /// Whether the call has ended (false: running, or killed).
    ended: bool,
}

/// The wall times of a fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallTime {
    /// This call (seconds).
    pub this_call: f64,
    /// Every call on the output folder, this one included (seconds).
    pub total: f64,
    /// The calls counted.
    pub calls: usize,
}

/// This call's clock: keeps its record in `OUT/calls/` up to date until dropped.
#[derive(Debug)]
pub struct CallClock {
    started: Instant,
    path: PathBuf,
    record: CallRecord,
    stop: Option<mpsc::Sender<()>>,
    beat: Option<std::thread::JoinHandle<()>>,
}

fn write_record(path: &Path, record: &CallRecord) -> Result<(), StudyError> {
    let text =
        serde_json::to_string(record).map_err(|e| StudyError::output(path, e.to_string()))?;
    atomic_write(path, text.as_bytes()).map_err(|e| StudyError::output(path, e))
}

impl CallClock {
    /// Starts the record of a call that began at `started`, shard `(i, n)`, in `out/calls/`.
    ///
    /// # Errors
    /// The folder or the record cannot be written.
    pub fn start(out: &Path, started: Instant, (i, n): (usize, usize)) -> Result<Self, StudyError> {
        let dir = out.join("calls");
        std::fs::create_dir_all(&dir).map_err(|e| StudyError::output(&dir, e))?;
        let since_epoch = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default()
            .saturating_sub(started.elapsed());
        let name = format!(
            "{}-{}-{i}of{n}.json",
            since_epoch.as_millis(),
            std::process::id()
        );
        let record = CallRecord {
            started_unix_seconds: since_epoch.as_secs_f64(),
            wall_seconds: started.elapsed().as_secs_f64(),
            shard: (n > 1).then(|| format!("{i}/{n}")),
            ended: false,
        };
        let path = dir.join(name);
        write_record(&path, &record)?;
        let (stop, stopped) = mpsc::channel::<()>();
        let (p, mut r) = (path.clone(), record.clone());
        let beat = std::thread::spawn(move || {
            while let Err(mpsc::RecvTimeoutError::Timeout) = stopped.recv_timeout(HEARTBEAT) {
                r.wall_seconds = started.elapsed().as_secs_f64();
                // A missed beat costs one second of the record at most: not an error.
                let _ = write_record(&p, &r);
            }
        });
        Ok(Self {
            started,
            path,
            record,
            stop: Some(stop),
            beat: Some(beat),
        })
    }

    /// This call's wall time, the total over every record in the folder (this call's as of
    /// now) and the number of calls. Records that cannot be read are left out.
    pub fn wall_time(&self) -> WallTime {
        let this_call = self.started.elapsed().as_secs_f64();
        let mut wall = WallTime {
            this_call,
            total: this_call,
            calls: 1,
        };
        let Some(dir) = self.path.parent() else {
            return wall;
        };
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = entry.path();
            let is_record = p.extension().is_some_and(|e| e == "json")
                && !p
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with('.'));
            if !is_record || p == self.path {
                continue;
            }
            let record = std::fs::read_to_string(&p)
                .ok()
                .and_then(|t| serde_json::from_str::<CallRecord>(&t).ok());
            if let Some(r) = record.filter(|r| r.wall_seconds.is_finite()) {
                wall.total += r.wall_seconds.max(0.0);
                wall.calls += 1;
            }
        }
        wall
    }
}

impl Drop for CallClock {
    /// Stops the heartbeat and writes the final record.
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(b) = self.beat.take() {
            let _ = b.join();
        }
        self.record.wall_seconds = self.started.elapsed().as_secs_f64();
        self.record.ended = true;
        let _ = write_record(&self.path, &self.record);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Goal: a running call's record keeps up with its wall time (what a kill leaves), the
    /// total adds the records of earlier calls (a killed one included) to this call's time,
    /// and the final record holds the whole call. Tolerances: a record may lag the clock by
    /// one heartbeat (1 s) plus scheduling; 0.3 s of slack for a loaded machine.
    #[test]
    fn the_total_wall_time_adds_every_call_on_the_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let calls = tmp.path().join("calls");
        std::fs::create_dir_all(&calls).unwrap();
        let killed =
            "{\"started_unix_seconds\":1.0,\"wall_seconds\":5.0,\"shard\":null,\"ended\":false}";
        std::fs::write(calls.join("1000-1-0of1.json"), killed).unwrap();
        std::fs::write(calls.join(".x.json.tmp"), "half a record").unwrap();
        let clock = CallClock::start(tmp.path(), Instant::now(), (0, 1)).unwrap();
        std::thread::sleep(Duration::from_millis(1600));
        let own = std::fs::read_dir(&calls)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .find(|p| p != &calls.join("1000-1-0of1.json") && !p.ends_with(".x.json.tmp"))
            .unwrap();
        let running: CallRecord =
            serde_json::from_str(&std::fs::read_to_string(&own).unwrap()).unwrap();
        assert!(!running.ended);
        assert!(
            running.wall_seconds >= 1.0 - 0.3 && running.wall_seconds <= 1.6 + 0.3,
            "{running:?}"
        );
        let w = clock.wall_time();
        assert_eq!(w.calls, 2);
        assert!((w.total - 5.0 - w.this_call).abs() < 1e-9, "{w:?}");
        assert!(w.this_call >= 1.6, "{w:?}");
        drop(clock);
        let last: CallRecord =
            serde_json::from_str(&std::fs::read_to_string(&own).unwrap()).unwrap();
        assert!(last.ended && last.wall_seconds >= w.this_call, "{last:?}");
    }
}
