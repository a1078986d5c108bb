//! Cross-crate and hardware-in-the-loop (HIL) test support for insideout.
//!
//! The HIL harness builds a firmware variant ([`FirmwareSpec`]: board, application, sensory set), runs it under
//! QEMU (the board's machine, [`HilBoard`]) with its UART on a loopback TCP socket, refuses it unless its boot status
//! reports that variant, and speaks the firmware's serial protocol ([`firmware_example::protocol`]) to it:
//!
//! ```no_run
//! use std::time::Duration;
//! use insideout_tests::{Firmware, QemuSession};
//!
//! let firmware = Firmware::locate()?; // the variant this test build compares against, built if need be
//! let mut qemu = QemuSession::start(&firmware, None, Duration::from_secs(30))?;
//! println!("model in flash: {:?}", qemu.boot_status());
//! qemu.stop();
//! # Ok::<(), insideout_tests::HarnessError>(())
//! ```
//!
//! Every session runs under a timeout: a watchdog kills QEMU when it expires, every read waits at most until then,
//! and dropping the session kills QEMU too.
#![deny(missing_docs)]

pub mod c_run;
pub mod control;
pub mod firmware;
pub mod fixtures;
pub mod fuzz_checks;

pub use firmware::{hil_target_dir, Firmware, FirmwareSpec, HilBoard, HIL_BOARD_ENV, HIL_CONTROL_ENV};

use std::fmt;
use std::io::{self, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use firmware_example::protocol::{self, Pushed, MAX_FRAME_LEN};
use firmware_example::{ModelStatus, Reply, Request};

/// The environment variable that points the harness at a firmware ELF.
pub const FIRMWARE_ELF_ENV: &str = "INSIDEOUT_FIRMWARE_ELF";

/// The QEMU binary the harness runs.
pub const QEMU: &str = "qemu-system-arm";

/// What went wrong in the harness.
#[derive(Debug)]
#[non_exhaustive]
pub enum HarnessError {
    /// `qemu-system-arm` is not installed.
    QemuMissing,
    /// No firmware ELF was found and building one failed.
    FirmwareUnavailable {
        /// What was tried and what to run.
        message: String,
    },
    /// An I/O error on the link or with the QEMU process.
    Io(io::Error),
    /// The session's timeout expired (QEMU was killed).
    Timeout {
        /// What the harness was waiting for.
        waiting_for: &'static str,
    },
    /// QEMU exited while the harness expected it to run.
    QemuExited {
        /// Its exit status.
        status: ExitStatus,
        /// What it printed (semihosting console, QEMU's own messages).
        console: String,
    },
    /// A frame from the firmware did not decode.
    BadReply(firmware_example::FrameError),
    /// The firmware sent something else than the harness expected.
    Unexpected {
        /// What was expected.
        expected: &'static str,
        /// What arrived.
        got: Box<Reply>,
    },
    /// A message did not fit in a frame.
    Encode(protocol::EncodeError),
    /// The firmware is not the variant the test compares against (another board, tanh kernel, sensory set or
    /// protocol version): it was not run.
    WrongFirmware {
        /// The ELF that booted.
        elf: PathBuf,
        /// The variant the test needs.
        expected: Box<FirmwareSpec>,
        /// What the firmware reported.
        found: firmware_example::FirmwareBuild,
    },
    /// The host's half of a closed loop (the simulator, the host's controller) refused its settings.
    Simulator(String),
    /// The firmware refused a step of a weight update (the old model keeps serving).
    UpdateRefused {
        /// The request refused.
        request: Box<Request>,
        /// Why.
        error: firmware_example::FrameError,
    },
}

impl fmt::Display for HarnessError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HarnessError::QemuMissing => {
                write!(f, "`{QEMU}` is not installed: run `./ci.sh` (it installs it) or `apt-get install qemu-system-arm`")
            }
            HarnessError::FirmwareUnavailable { message } => f.write_str(message),
            HarnessError::Io(e) => write!(f, "I/O error with QEMU: {e}"),
            HarnessError::Timeout { waiting_for } => {
                write!(f, "timed out waiting for {waiting_for}; QEMU was killed")
            }
            HarnessError::QemuExited { status, console } => {
                write!(f, "QEMU exited early ({status}); console:\n{console}")
            }
            HarnessError::BadReply(e) => write!(f, "undecodable frame from the firmware: {e}"),
            HarnessError::Unexpected { expected, got } => {
                write!(f, "expected {expected}, the firmware sent {got:?}")
            }
            HarnessError::Encode(e) => write!(f, "{e}"),
            HarnessError::WrongFirmware {
                elf,
                expected,
                found,
            } => write!(
                f,
                "{} is the wrong firmware: it reports board {}, tanh {}, sensory set {}, control task {} Hz, \
                 protocol {}; the test compares against {} (board {}, tanh {}, set {}, control task {} Hz, protocol \
                 {}). Unset {FIRMWARE_ELF_ENV} to let \
                 the harness build the right one, or build it with `cargo build -p {} --bin {} --profile \
                 firmware --target {} --features {}`",
                elf.display(),
                found.board.name(),
                found.tanh.name(),
                found.sensory_set,
                found.control_rate_hz,
                found.protocol_version,
                expected.label(),
                expected.board.name(),
                expected.expected_build().tanh.name(),
                expected.sensory_set.code(),
                expected.expected_build().control_rate_hz,
                firmware_example::identity::PROTOCOL_VERSION,
                expected.board.crate_name(),
                expected.binary(),
                expected.board.target(),
                expected.features().join(",")
            ),
            HarnessError::Simulator(message) => f.write_str(message),
            HarnessError::UpdateRefused { request, error } => {
                write!(f, "the firmware refused the update at {request:?}: {error}")
            }
        }
    }
}

impl std::error::Error for HarnessError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            HarnessError::Io(e) => Some(e),
            HarnessError::BadReply(e) => Some(e),
            HarnessError::Encode(e) => Some(e),
            _ => None,
        }
    }
}

impl From<io::Error> for HarnessError {
    fn from(e: io::Error) -> Self {
        HarnessError::Io(e)
    }
}

/// The workspace root (the parent of this crate).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// Whether `qemu-system-arm` runs on this machine.
pub fn qemu_available() -> bool {
    Command::new(QEMU)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

/// How to start QEMU.
#[derive(Debug, Clone)]
pub struct QemuOptions {
    /// The firmware (its ELF, and the variant its boot status must report).
    pub firmware: Firmware,
    /// A weight blob to load at the board's slot A ([`HilBoard::blob_address`], `-device loader`); `None` leaves
    /// the region erased.
    pub blob: Option<PathBuf>,
    /// The whole session's time limit.
    pub timeout: Duration,
    /// `-icount shift=N`: deterministic virtual time, one instruction per 2^N ns (needed for instruction counts).
    pub icount_shift: Option<u8>,
    /// Arguments the firmware reads over semihosting (e.g. `["self-test"]`).
    pub firmware_args: Vec<String>,
    /// Wait for the firmware's boot status report before returning from [`QemuSession::start_with`].
    pub expect_boot_report: bool,
    /// A QEMU monitor on this Unix socket (`-monitor unix:PATH,server=on,wait=off`) instead of none, to stop the
    /// machine and save memory from outside ([`QemuMonitor`]).
    pub monitor: Option<PathBuf>,
    /// Another QEMU machine and CPU than the board's, for the same image (`("mps2-an500", Some("cortex-m7"))` runs
    /// the mps2-an386 firmware on a Cortex-M7 with the same memory map).
    pub machine_override: Option<(&'static str, Option<&'static str>)>,
}

impl QemuOptions {
    /// Options for `firmware` with an erased blob region, a 30 s timeout, no icount.
    pub fn new(firmware: &Firmware) -> Self {
        QemuOptions {
            firmware: firmware.clone(),
            blob: None,
            timeout: Duration::from_secs(30),
            icount_shift: None,
            firmware_args: Vec::new(),
            expect_boot_report: true,
            monitor: None,
            machine_override: None,
        }
    }

    /// The `qemu-system-arm` arguments, the board's first UART connecting to `127.0.0.1:port`.
    pub fn qemu_args(&self, port: u16) -> Vec<String> {
        let mut semihosting = String::from("enable=on,target=native,arg=firmware-example");
        for arg in &self.firmware_args {
            semihosting.push_str(",arg=");
            semihosting.push_str(arg);
        }
        let board = self.firmware.spec.board;
        let (machine, cpu) = self.machine_override.unwrap_or(board.machine());
        let mut args: Vec<String> = vec!["-machine".into(), machine.into()];
        if let Some(cpu) = cpu {
            args.extend(["-cpu".into(), cpu.into()]);
        }
        args.extend(["-display", "none", "-monitor"].map(String::from));
        args.push(match &self.monitor {
            Some(socket) => format!("unix:{},server=on,wait=off", socket.display()),
            None => "none".to_string(),
        });
        args.push("-serial".to_string());
        args.push(format!("tcp:127.0.0.1:{port},nodelay=on"));
        args.extend(["-semihosting-config".to_string(), semihosting]);
        args.extend(["-kernel".to_string(), self.firmware.elf.display().to_string()]);
        if let Some(blob) = &self.blob {
            args.push("-device".into());
            args.push(format!(
                "loader,file={},addr={:#x},force-raw=on",
                blob.display(),
                board.blob_address()
            ));
        }
        if let Some(shift) = self.icount_shift {
            args.push("-icount".into());
            args.push(format!("shift={shift}"));
        }
        args
    }
}

/// A finished weight update ([`QemuSession::update`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport {
    /// The slot the firmware wrote.
    pub slot: u8,
    /// Its new sequence number.
    pub sequence: u32,
    /// Requests sent (begin, chunks, commit).
    pub requests: usize,
    /// Wall time of the whole update (s).
    pub seconds: f64,
}

/// A QEMU monitor on a Unix socket ([`QemuOptions::monitor`]): stop the machine, save its memory.
pub struct QemuMonitor {
    stream: std::os::unix::net::UnixStream,
}

impl QemuMonitor {
    /// Connects to the monitor socket (retrying until QEMU has created it, up to `timeout`).
    pub fn connect(socket: &Path, timeout: Duration) -> Result<QemuMonitor, HarnessError> {
        let deadline = Instant::now() + timeout;
        loop {
            match std::os::unix::net::UnixStream::connect(socket) {
                Ok(stream) => {
                    stream.set_read_timeout(Some(Duration::from_millis(200)))?;
                    let mut monitor = QemuMonitor { stream };
                    monitor.drain();
                    return Ok(monitor);
                }
                Err(_) if Instant::now() < deadline => thread::sleep(Duration::from_millis(5)),
                Err(e) => return Err(e.into()),
            }
        }
    }

    fn drain(&mut self) -> String {
        let mut text = Vec::new();
        let mut buffer = [0u8; 4096];
        while let Ok(n) = self.stream.read(&mut buffer) {
            if n == 0 {
                break;
            }
            text.extend_from_slice(&buffer[..n]);
            if text.ends_with(b"(qemu) ") {
                break;
            }
        }
        String::from_utf8_lossy(&text).into_owned()
    }

    /// Runs one monitor command and returns its output.
    pub fn command(&mut self, command: &str) -> Result<String, HarnessError> {
        self.stream.write_all(command.as_bytes())?;
        self.stream.write_all(b"\n")?;
        Ok(self.drain())
    }

    /// Stops the machine between two instructions (`stop`).
    pub fn stop_machine(&mut self) -> Result<(), HarnessError> {
        self.command("stop").map(|_| ())
    }

    /// Saves `len` bytes of guest memory from `address`, as the CPU sees it, to `file` (`memsave`: through the CPU's
    /// address space, which also reaches the nRF51's flash and mps2-an505's secure aliases), waiting until the file
    /// is whole.
    pub fn save_memory(&mut self, address: u32, len: u32, file: &Path) -> Result<(), HarnessError> {
        self.command(&format!("memsave {address:#x} {len} \"{}\"", file.display()))?;
        let deadline = Instant::now() + Duration::from_secs(5);
        while std::fs::metadata(file).map_or(true, |m| m.len() < u64::from(len)) {
            if Instant::now() > deadline {
                return Err(HarnessError::Timeout {
                    waiting_for: "memsave to write the memory image",
                });
            }
            thread::sleep(Duration::from_millis(2));
        }
        Ok(())
    }
}

/// A running QEMU with the firmware, its UART0 connected to the harness.
pub struct QemuSession {
    child: Arc<Mutex<Child>>,
    stream: TcpStream,
    accumulator: protocol::LinkAccumulator,
    deadline: Instant,
    console: Arc<Mutex<Vec<u8>>>,
    console_threads: Vec<JoinHandle<()>>,
    watchdog: Option<(mpsc::Sender<()>, JoinHandle<()>)>,
    boot_status: Option<ModelStatus>,
}

impl fmt::Debug for QemuSession {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("QemuSession")
            .field("boot_status", &self.boot_status)
            .finish_non_exhaustive()
    }
}

impl QemuSession {
    /// Starts `firmware` under QEMU with `blob` in the weight-blob region, waits for its boot status report (and
    /// refuses a firmware that is not the variant it should be), and kills it after `timeout` at the latest.
    pub fn start(firmware: &Firmware, blob: Option<&Path>, timeout: Duration) -> Result<Self, HarnessError> {
        let mut options = QemuOptions::new(firmware);
        options.blob = blob.map(Path::to_path_buf);
        options.timeout = timeout;
        Self::start_with(&options)
    }

    /// Starts QEMU as `options` say.
    pub fn start_with(options: &QemuOptions) -> Result<Self, HarnessError> {
        if !qemu_available() {
            return Err(HarnessError::QemuMissing);
        }
        let deadline = Instant::now() + options.timeout;
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let port = listener.local_addr()?.port();
        let mut child = Command::new(QEMU)
            .args(options.qemu_args(port))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let console = Arc::new(Mutex::new(Vec::new()));
        let mut console_threads = Vec::new();
        if let Some(out) = child.stdout.take() {
            console_threads.push(collect(out, Arc::clone(&console)));
        }
        if let Some(err) = child.stderr.take() {
            console_threads.push(collect(err, Arc::clone(&console)));
        }
        let child = Arc::new(Mutex::new(child));
        let watchdog = spawn_watchdog(Arc::clone(&child), options.timeout);
        let stream = match accept_until(&listener, deadline, &child) {
            Ok(stream) => stream,
            Err(e) => {
                if let Ok(mut child) = child.lock() {
                    let _ = child.kill();
                    let _ = child.wait();
                }
                for handle in console_threads {
                    let _ = handle.join();
                }
                let _ = watchdog.0.send(());
                return Err(match e {
                    HarnessError::QemuExited { status, .. } => HarnessError::QemuExited {
                        status,
                        console: console
                            .lock()
                            .map(|c| String::from_utf8_lossy(&c).into_owned())
                            .unwrap_or_default(),
                    },
                    other => other,
                });
            }
        };
        let mut session = QemuSession {
            child,
            stream,
            accumulator: protocol::LinkAccumulator::new(),
            deadline,
            console,
            console_threads,
            watchdog: Some(watchdog),
            boot_status: None,
        };
        session.stream.set_nodelay(true)?;
        if options.expect_boot_report {
            match session.receive()? {
                Reply::Status {
                    seq: None,
                    model,
                    build,
                } => {
                    let expected = options.firmware.spec.expected_build();
                    if build != expected {
                        session.kill();
                        return Err(HarnessError::WrongFirmware {
                            elf: options.firmware.elf.clone(),
                            expected: Box::new(options.firmware.spec),
                            found: build,
                        });
                    }
                    session.boot_status = Some(model);
                }
                other => {
                    return Err(HarnessError::Unexpected {
                        expected: "the boot status report",
                        got: other.into(),
                    })
                }
            }
        }
        Ok(session)
    }

    /// The model status the firmware reported at boot.
    pub fn boot_status(&self) -> Option<ModelStatus> {
        self.boot_status
    }

    /// Sends one request frame.
    pub fn send(&mut self, request: &Request) -> Result<(), HarnessError> {
        let mut out = [0u8; MAX_FRAME_LEN];
        let frame = protocol::encode_frame(request, &mut out).map_err(HarnessError::Encode)?;
        self.stream.write_all(frame)?;
        Ok(())
    }

    /// A second handle on the link (the TCP connection to UART0), for a client of its own, such as
    /// `insideout_cli::flash_update::update_over`. Replies read through it are not seen by this session.
    pub fn link(&self) -> Result<TcpStream, HarnessError> {
        Ok(self.stream.try_clone()?)
    }

    /// Sends raw bytes (for malformed-frame tests).
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<(), HarnessError> {
        self.stream.write_all(bytes)?;
        Ok(())
    }

    /// Waits for the next reply frame.
    pub fn receive(&mut self) -> Result<Reply, HarnessError> {
        let mut byte = [0u8; 1];
        loop {
            let left = self.deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                self.kill();
                return Err(HarnessError::Timeout {
                    waiting_for: "a reply frame",
                });
            }
            self.stream.set_read_timeout(Some(left))?;
            match self.stream.read(&mut byte) {
                Ok(0) => return Err(self.exited_error()),
                Ok(_) => match self.accumulator.push(byte[0]) {
                    Pushed::Pending => {}
                    Pushed::Frame(frame) => {
                        return protocol::decode_frame(frame).map_err(HarnessError::BadReply)
                    }
                    Pushed::Overflow => {
                        return Err(HarnessError::BadReply(firmware_example::FrameError::TooLong))
                    }
                },
                Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {}
                Err(e) if e.kind() == io::ErrorKind::ConnectionReset => return Err(self.exited_error()),
                Err(e) => return Err(e.into()),
            }
        }
    }

    /// Updates the firmware's weights over the link ([`firmware_example::client::requests`]): one request in flight,
    /// each reply checked; `on_step(done, total)` after each accepted step. Returns the slot and sequence number
    /// the firmware committed.
    pub fn update(
        &mut self,
        blob: &[u8],
        first_seq: u32,
        on_step: &mut dyn FnMut(usize, usize),
    ) -> Result<UpdateReport, HarnessError> {
        use firmware_example::client::{check_reply, requests, Step};
        let started = Instant::now();
        let total = requests(blob, first_seq).count();
        for (k, request) in requests(blob, first_seq).enumerate() {
            self.send(&request)?;
            loop {
                let reply = self.receive()?;
                match check_reply(&request, &reply) {
                    Step::Accepted => break,
                    Step::Committed { slot, sequence } => {
                        on_step(k + 1, total);
                        return Ok(UpdateReport {
                            slot,
                            sequence,
                            requests: total,
                            seconds: started.elapsed().as_secs_f64(),
                        });
                    }
                    Step::Refused(error) => {
                        return Err(HarnessError::UpdateRefused {
                            request: Box::new(request),
                            error,
                        })
                    }
                    Step::Other => continue,
                }
            }
            on_step(k + 1, total);
        }
        Err(HarnessError::Unexpected {
            expected: "the commit's reply",
            got: Box::new(Reply::Status {
                seq: None,
                model: ModelStatus::Invalid {
                    error: firmware_example::BlobFault::Malformed,
                },
                build: firmware_example::FirmwareBuild::for_board(firmware_example::Board::Host),
            }),
        })
    }

    /// Sends `request` and waits for its reply.
    pub fn request(&mut self, request: &Request) -> Result<Reply, HarnessError> {
        self.send(request)?;
        self.receive()
    }

    /// Asks for one estimate; returns `(joint_angle_rad, extrapolating)` or the firmware's error reply.
    pub fn estimate(
        &mut self,
        seq: u32,
        sensors: &[f32],
    ) -> Result<Result<(f32, bool), Reply>, HarnessError> {
        let sensors = heapless::Vec::from_slice(sensors)
            .map_err(|_| HarnessError::Encode(protocol::EncodeError::TooLong))?;
        match self.request(&Request::Estimate { seq, sensors })? {
            Reply::Estimate {
                seq: s,
                joint_angle_rad,
                extrapolating,
            } if s == seq => Ok(Ok((joint_angle_rad, extrapolating))),
            other => Ok(Err(other)),
        }
    }

    /// Streams many estimate requests, keeping up to `window` frames in flight (the link stays full); returns
    /// the replies in order.
    pub fn estimate_stream(
        &mut self,
        first_seq: u32,
        samples: &[Vec<f32>],
        window: usize,
    ) -> Result<Vec<Reply>, HarnessError> {
        let window = window.max(1);
        let mut replies = Vec::with_capacity(samples.len());
        let mut sent = 0usize;
        while replies.len() < samples.len() {
            while sent < samples.len() && sent - replies.len() < window {
                let sensors = heapless::Vec::from_slice(&samples[sent])
                    .map_err(|_| HarnessError::Encode(protocol::EncodeError::TooLong))?;
                self.send(&Request::Estimate {
                    seq: first_seq.wrapping_add(sent as u32),
                    sensors,
                })?;
                sent += 1;
            }
            replies.push(self.receive()?);
        }
        Ok(replies)
    }

    /// Waits (until the session's deadline) for QEMU to exit; returns its status and console output.
    pub fn wait_exit(mut self) -> Result<(ExitStatus, String), HarnessError> {
        loop {
            let exited = self.child.lock().map_err(|_| poisoned())?.try_wait()?;
            if let Some(status) = exited {
                self.join_console();
                return Ok((status, self.console()));
            }
            if Instant::now() >= self.deadline {
                self.kill();
                return Err(HarnessError::Timeout {
                    waiting_for: "QEMU to exit",
                });
            }
            thread::sleep(Duration::from_millis(10));
        }
    }

    /// What QEMU has printed so far (the firmware's semihosting console and QEMU's own messages).
    pub fn console(&self) -> String {
        self.console
            .lock()
            .map(|c| String::from_utf8_lossy(&c).into_owned())
            .unwrap_or_default()
    }

    /// Kills QEMU.
    pub fn stop(mut self) {
        self.kill();
    }

    fn kill(&mut self) {
        if let Ok(mut child) = self.child.lock() {
            let _ = child.kill();
            let _ = child.wait();
        }
        if let Some((stop, handle)) = self.watchdog.take() {
            let _ = stop.send(());
            let _ = handle.join();
        }
    }

    fn join_console(&mut self) {
        for handle in self.console_threads.drain(..) {
            let _ = handle.join();
        }
    }

    fn exited_error(&mut self) -> HarnessError {
        let wait_until = Instant::now() + Duration::from_secs(2);
        loop {
            let status = self
                .child
                .lock()
                .ok()
                .and_then(|mut c| c.try_wait().ok().flatten());
            if let Some(status) = status {
                self.join_console();
                return HarnessError::QemuExited {
                    status,
                    console: self.console(),
                };
            }
            if Instant::now() >= wait_until {
                return HarnessError::Io(io::Error::new(
                    io::ErrorKind::UnexpectedEof,
                    "QEMU closed the UART link",
                ));
            }
            thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for QemuSession {
    fn drop(&mut self) {
        self.kill();
    }
}

fn poisoned() -> HarnessError {
    HarnessError::Io(io::Error::other("QEMU process lock poisoned"))
}

fn collect(mut source: impl Read + Send + 'static, sink: Arc<Mutex<Vec<u8>>>) -> JoinHandle<()> {
    thread::spawn(move || {
        let mut buf = [0u8; 512];
        while let Ok(n) = source.read(&mut buf) {
            if n == 0 {
                break;
            }
            if let Ok(mut sink) = sink.lock() {
                sink.extend_from_slice(&buf[..n]);
            }
        }
    })
}

fn spawn_watchdog(child: Arc<Mutex<Child>>, timeout: Duration) -> (mpsc::Sender<()>, JoinHandle<()>) {
    let (stop, stopped) = mpsc::channel::<()>();
    let handle = thread::spawn(move || {
        if let Err(mpsc::RecvTimeoutError::Timeout) = stopped.recv_timeout(timeout) {
            if let Ok(mut child) = child.lock() {
                let _ = child.kill();
            }
        }
    });
    (stop, handle)
}

fn accept_until(
    listener: &TcpListener,
    deadline: Instant,
    child: &Mutex<Child>,
) -> Result<TcpStream, HarnessError> {
    listener.set_nonblocking(true)?;
    loop {
        if let Some(status) = child.lock().map_err(|_| poisoned())?.try_wait()? {
            return Err(HarnessError::QemuExited {
                status,
                console: String::new(),
            });
        }
        match listener.accept() {
            Ok((stream, _)) => {
                stream.set_nonblocking(false)?;
                return Ok(stream);
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                if Instant::now() >= deadline {
                    return Err(HarnessError::Timeout {
                        waiting_for: "QEMU to connect its UART",
                    });
                }
                thread::sleep(Duration::from_millis(5));
            }
            Err(e) => return Err(e.into()),
        }
    }
}
