//! The external detector's processes: one per worker thread that needs one,
//! each with its own folder of frame files, kept for the whole run.
//!
//! What can go wrong is the detector's, never the run's: a reply that is not
//! one, or none within the timeout, is that frame's error (a late reply is
//! recognised by its frame number and dropped). A process that exits is
//! started again once, for the same frame; when it exits a second time the
//! run stops asking: every later frame is an error, and [`Pool::stopped`]
//! says why, which `eval` turns into exit code 3 after writing its files.

use super::{Answer, ExternalGrasp, HandSize, PROTOCOL_VERSION, Request, parse_reply};
use crate::error::{Error, Result};
use crate::sensor::Frame;
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// The running detectors of one run.
pub struct Pool {
    command: String,
    timeout: Duration,
    idle: Mutex<Vec<Worker>>,
    /// Processes started so far (each one's folder is numbered by it).
    started: AtomicUsize,
    stopped: Mutex<Option<String>>,
}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pool")
            .field("command", &self.command)
            .field("timeout", &self.timeout)
            .finish_non_exhaustive()
    }
}

/// One running detector and the folder its frames are written to.
struct Worker {
    child: Child,
    stdin: ChildStdin,
    replies: Receiver<String>,
    /// The thread reading the replies.
    reader: std::thread::JoinHandle<()>,
    dir: PathBuf,
    restarted: bool,
}

impl Pool {
    /// A pool for `command` (run by `sh -c`), answering within `timeout`.
    /// Nothing starts until the first frame is asked for.
    pub fn new(command: &str, timeout: Duration) -> Pool {
        Pool {
            command: command.to_string(),
            timeout,
            idle: Mutex::new(Vec::new()),
            started: AtomicUsize::new(0),
            stopped: Mutex::new(None),
        }
    }

    pub fn command(&self) -> &str {
        &self.command
    }

    /// Why the run stopped asking the detector, if it did.
    pub fn stopped(&self) -> Option<String> {
        self.stopped
            .lock()
            .expect("no panics hold the lock")
            .clone()
    }

    /// The detector's grasps for one frame, or why there are none.
    pub fn ask(
        &self,
        frame_number: u64,
        frame: &Frame,
        hand: HandSize,
    ) -> std::result::Result<Vec<ExternalGrasp>, String> {
        if let Some(why) = self.stopped() {
            return Err(why);
        }
        let popped = self.idle.lock().expect("no panics hold the lock").pop();
        let mut worker = match popped {
            Some(w) => w,
            None => self.start(false).map_err(|e| self.stop(e.to_string()))?,
        };
        let answer = loop {
            match self.exchange(&mut worker, frame_number, frame, hand) {
                Ok(answer) => break answer,
                Err(Exit(why)) if !worker.restarted => {
                    eprintln!(
                        "edgegrasp: the detector `{}` {why}; starting it again",
                        self.command
                    );
                    worker.end();
                    worker = self.start(true).map_err(|e| self.stop(e.to_string()))?;
                }
                Err(Exit(why)) => {
                    worker.end();
                    return Err(self.stop(format!(
                        "the detector `{}` {why} again after a restart",
                        self.command
                    )));
                }
            }
        };
        self.idle
            .lock()
            .expect("no panics hold the lock")
            .push(worker);
        answer
    }

    /// Records why the run stops asking (the first reason wins) and returns it.
    fn stop(&self, why: String) -> String {
        let mut stopped = self.stopped.lock().expect("no panics hold the lock");
        stopped.get_or_insert(why).clone()
    }

    fn start(&self, restarted: bool) -> Result<Worker> {
        let slot = self.started.fetch_add(1, Ordering::SeqCst) + 1;
        let dir =
            std::env::temp_dir().join(format!("edgegrasp-external-{}-{slot}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        let mut child = Command::new("sh")
            .arg("-c")
            .arg(&self.command)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| Error::External(format!("cannot start `{}`: {e}", self.command)))?;
        let stdin = child.stdin.take().expect("stdin is piped");
        let stdout = child.stdout.take().expect("stdout is piped");
        let (send, replies) = std::sync::mpsc::channel();
        // Lines arrive on a thread of their own, so that a silent detector
        // only costs the timeout; the thread ends when stdout closes.
        let reader = std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if send.send(line).is_err() {
                    break;
                }
            }
        });
        Ok(Worker {
            child,
            stdin,
            replies,
            reader,
            dir,
            restarted,
        })
    }

    /// Writes the frame, sends its request and waits for its reply.
    fn exchange(
        &self,
        worker: &mut Worker,
        frame_number: u64,
        frame: &Frame,
        hand: HandSize,
    ) -> std::result::Result<std::result::Result<Vec<ExternalGrasp>, String>, Exit> {
        let files = match crate::sensor::frame::frame_files(frame) {
            Ok(f) => f,
            Err(e) => return Ok(Err(format!("cannot encode the frame: {e}"))),
        };
        for (name, bytes) in &files {
            let path = worker.dir.join(name);
            if let Err(e) = std::fs::write(&path, bytes) {
                return Ok(Err(format!("cannot write {}: {e}", path.display())));
            }
        }
        let (color, depth_png, depth_npy, camera) = (
            worker.dir.join("color.png"),
            worker.dir.join("depth.png"),
            worker.dir.join("depth.npy"),
            worker.dir.join("camera.json"),
        );
        let request = Request {
            version: PROTOCOL_VERSION,
            frame: frame_number,
            color: &color,
            depth_png: &depth_png,
            depth_npy: &depth_npy,
            camera: &camera,
            gripper: hand,
        };
        let mut line = serde_json::to_vec(&request).expect("requests serialise");
        line.push(b'\n');
        if worker
            .stdin
            .write_all(&line)
            .and_then(|()| worker.stdin.flush())
            .is_err()
        {
            return Err(Exit(worker.exit_status()));
        }
        let deadline = Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match worker.replies.recv_timeout(left) {
                Ok(reply) => match parse_reply(&reply, frame_number) {
                    Answer::Frame(answer) => return Ok(answer),
                    Answer::Other(_) => continue, // a late reply to an earlier frame
                },
                Err(RecvTimeoutError::Timeout) => {
                    return Ok(Err(format!(
                        "no reply within {:.1} s",
                        self.timeout.as_secs_f64()
                    )));
                }
                Err(RecvTimeoutError::Disconnected) => return Err(Exit(worker.exit_status())),
            }
        }
    }
}

/// The detector exited (how, in words).
struct Exit(String);

impl Worker {
    /// How the process ended, once it has (waiting a moment for it).
    fn exit_status(&mut self) -> String {
        for _ in 0..50 {
            if let Ok(Some(status)) = self.child.try_wait() {
                return format!("exited ({status})");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        "closed its output".to_string()
    }

    /// Closes its input (a detector's cue to exit), gives it a moment, then
    /// kills it; removes its folder.
    fn end(self) {
        let Worker {
            mut child,
            stdin,
            reader,
            dir,
            ..
        } = self;
        drop(stdin);
        let deadline = Instant::now() + Duration::from_millis(500);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        if let Ok(None) = child.try_wait() {
            let _ = child.kill();
            let _ = child.wait();
        }
        // Joined, so that no thread of ours is still exiting when the process
        // exits; not waited for when a process the detector started keeps its
        // output open.
        let deadline = Instant::now() + Duration::from_millis(500);
        while !reader.is_finished() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        if reader.is_finished() {
            let _ = reader.join();
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        let workers = std::mem::take(self.idle.get_mut().expect("no panics hold the lock"));
        for w in workers {
            w.end();
        }
    }
}
