//! The host's side of the board link: byte streams to a board, and a
//! [`Plant`](mintime_core::learn::Plant) that runs trials over them.
//!
//! The board executes the bang-bang schedule on the plant and measures it;
//! the host computes the updates. Between them runs the line protocol of
//! [`mintime_board`] (framing, messages, exchange rules).
//!
//! - [`Link`]: a byte stream with timeouts (write a frame, read what has
//!   arrived, reconnect);
//! - [`mock::MockLink`]: an in-process board (the board crate's service
//!   over the host's own simulated plant, in a thread) behind a byte pipe
//!   with seeded fault injection: bit flips, lost bytes, dropped,
//!   duplicated and delayed frames, disconnects. It records what each side
//!   sent and what each side's decoder accepted, to prove that no
//!   corrupted frame is ever taken;
//! - [`serial::SerialLink`]: a serial port (the `serialport` crate);
//! - [`tcp::TcpLink`]: a TCP stream (an emulated microcontroller listening
//!   on a local port);
//! - [`plant::LinkPlant`]: the learner's
//!   [`Plant`](mintime_core::learn::Plant) over any link:
//!   handshake, plant setup, schedule load (validated on the board), run,
//!   samples chunk by chunk with timeouts and retransmissions; a trial that
//!   cannot be had whole is an error, never a measurement;
//! - [`serve`]: a board behind any `Read + Write` stream (a test's
//!   pseudo-terminal or socket).
//!
//! `mintime learn --plant sim|mock|serial:PATH[,BAUD]|tcp:HOST:PORT|qemu[:IMAGE]|qemu-realtime[:IMAGE]`
//! chooses the plant ([`PlantSpec`]), `--faults` the mock link's faults
//! ([`Faults`]).

pub mod mock;
pub mod plant;
pub mod serial;
pub mod tcp;

use std::fmt;
use std::io::{self, Read, Write};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use mintime_board::plants::acrobot_param_list;
use mintime_board::protocol::{
    encode_model, model_crc, PlantModel, MAX_MODEL_BYTES, MAX_MODEL_INSTRUCTIONS,
};
use mintime_board::{Board, BoardIo, BoardPlant, PlantSetup};
use mintime_core::limits::MAX_STATES;
use mintime_core::models::{acrobot, Acrobot};

use crate::error::CliError;
use crate::learning::{Experiment, CAPACITY, SAMPLES};

pub use mock::MockLink;
pub use plant::{LinkOptions, LinkPlant, LinkStats};
pub use serial::SerialLink;
pub use tcp::TcpLink;

/// A byte stream to a board.
pub trait Link {
    /// Writes one whole frame.
    fn send(&mut self, frame: &[u8]) -> io::Result<()>;
    /// Reads what has arrived, waiting up to `timeout` for the first byte;
    /// `Ok(0)`: nothing came. An error means the link is broken.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// Re-makes a broken link.
    fn reconnect(&mut self) -> io::Result<()>;
    /// Told of every line that passed the frame checks (for audits).
    fn accepted(&mut self, _line: &[u8]) {}
    /// What the link is, for messages.
    fn describe(&self) -> String;
}

impl<L: Link + ?Sized> Link for Box<L> {
    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        (**self).send(frame)
    }
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        (**self).recv(buf, timeout)
    }
    fn reconnect(&mut self) -> io::Result<()> {
        (**self).reconnect()
    }
    fn accepted(&mut self, line: &[u8]) {
        (**self).accepted(line)
    }
    fn describe(&self) -> String {
        (**self).describe()
    }
}

/// A board behind a byte stream, whatever its plant and capacity.
pub trait ByteBoard: Send {
    /// Takes received bytes, sends the responses through `io`.
    fn receive(&mut self, bytes: &[u8], io: &mut dyn BoardIo);
    /// Forgets a partial line.
    fn reset_link(&mut self);
}

impl<P: BoardPlant + Send, const K: usize> ByteBoard for Board<P, K> {
    fn receive(&mut self, bytes: &[u8], io: &mut dyn BoardIo) {
        Board::receive(self, bytes, io)
    }
    fn reset_link(&mut self) {
        Board::reset_link(self)
    }
}

/// The mock board of `--plant mock`: the board crate's service over the
/// exact-switching simulation of the acrobot.
pub type AcrobotBoard = Board<mintime_board::ExactPlant<Acrobot<f64>, 4, 1, SAMPLES>, CAPACITY>;

/// A boxed [`AcrobotBoard`] (built on the heap: its sample buffer is
/// large).
pub fn acrobot_board() -> Box<AcrobotBoard> {
    Box::new(Board::new(mintime_board::ExactPlant::new()))
}

/// Serves `board` over a stream until `stop` is set or the stream fails.
/// The stream's reads must time out (so that `stop` is seen); a timeout
/// or an interrupted read is not a failure.
pub fn serve<S: Read + Write>(
    stream: &mut S,
    board: &mut dyn ByteBoard,
    stop: &AtomicBool,
) -> io::Result<()> {
    let mut buf = [0u8; 4096];
    while !stop.load(Ordering::Relaxed) {
        let n = match stream.read(&mut buf) {
            Ok(0) => return Ok(()),
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut
                        | io::ErrorKind::WouldBlock
                        | io::ErrorKind::Interrupted
                ) =>
            {
                continue
            }
            Err(e) => return Err(e),
        };
        let mut failed = None;
        board.receive(&buf[..n], &mut |frame: &[u8]| {
            if failed.is_none() {
                if let Err(e) = stream.write_all(frame).and_then(|()| stream.flush()) {
                    failed = Some(e);
                }
            }
        });
        if let Some(e) = failed {
            return Err(e);
        }
    }
    Ok(())
}

/// `--plant`: where trials run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PlantSpec {
    /// The in-process simulated plant.
    Sim,
    /// The in-process mock board over a byte pipe (see `--faults`).
    Mock,
    /// The in-process virtual board ([`VirtualBoard`]: the firmware's
    /// real-time tasks, the plant in `f32`) over the same byte pipe.
    Virtual,
    /// A board on a serial port.
    Serial {
        /// The device, e.g. `/dev/ttyACM0`.
        path: String,
        /// Baud rate.
        baud: u32,
    },
    /// A board (an emulated microcontroller) listening on a TCP port.
    Tcp {
        /// `HOST:PORT`.
        addr: String,
    },
    /// The firmware image under QEMU (`mps2-an386`, Cortex-M4), started for
    /// the run with its UART on a loopback TCP socket and shut down after.
    /// Guest time is tied to instructions (`-icount shift=6`); `sleep=off`
    /// (fast: idle guest time is skipped) unless `realtime` (`sleep=on`:
    /// guest time tracks the wall clock, a trial lasts `tf`).
    Qemu {
        /// The image; `None`: the first of [`firmware_candidates`] that
        /// exists (`$MINTIME_FIRMWARE` when set).
        image: Option<String>,
        /// Guest time tracks the wall clock.
        realtime: bool,
    },
}

/// QEMU's `-icount shift`: one guest instruction per `2^6` ns of guest
/// time, 15.6 M instructions per guest second (below the AN386's 25 MHz,
/// so a tick that fits here fits on the part).
pub const QEMU_ICOUNT_SHIFT: u32 = 6;

/// Guest instructions per second of guest time under [`QEMU_ICOUNT_SHIFT`].
pub const QEMU_INSTRUCTIONS_PER_S: f64 = 1e9 / (1u64 << QEMU_ICOUNT_SHIFT) as f64;

/// The guest instructions `seconds` of busy guest time stand for under
/// QEMU's `-icount`.
pub fn qemu_instructions(seconds: f64) -> u64 {
    (seconds * QEMU_INSTRUCTIONS_PER_S).round() as u64
}

/// A QEMU process serving the firmware; killed when dropped, and by the
/// kernel when mintime dies (`PR_SET_PDEATHSIG`), so that no kill leaves
/// it running.
pub struct QemuBoard {
    child: std::process::Child,
    /// The last [`QEMU_STDERR_KEEP`] bytes QEMU wrote to its stderr.
    stderr: std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
}

/// How much of QEMU's stderr is kept to show when the board fails (bytes).
pub const QEMU_STDERR_KEEP: usize = 4096;

impl Drop for QemuBoard {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Where `--plant qemu` looks for the image when none is given, in order:
/// `$MINTIME_FIRMWARE`; the firmware build beside the workspace the
/// running executable belongs to (`…/target/release/mintime` →
/// `…/firmware/target/…`); the one of the workspace mintime was built in;
/// and the path relative to the current directory.
pub fn firmware_candidates() -> Vec<std::path::PathBuf> {
    use std::path::{Path, PathBuf};
    const IMAGE: &str = "firmware/target/thumbv7em-none-eabihf/release/mintime-firmware";
    let mut out = Vec::new();
    if let Some(p) = std::env::var_os("MINTIME_FIRMWARE") {
        out.push(PathBuf::from(p));
        return out;
    }
    if let Ok(exe) = std::env::current_exe() {
        // target/<profile>/mintime, or target/<profile>/deps/… for tests.
        for root in exe.ancestors().skip(1).take(4) {
            if root.join("Cargo.toml").is_file() {
                out.push(root.join(IMAGE));
                break;
            }
        }
    }
    let built_in = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(IMAGE);
    out.push(built_in);
    out.push(PathBuf::from(IMAGE));
    out.dedup();
    out
}

/// The image `--plant qemu` runs: `image` when given, else the first of
/// [`firmware_candidates`] that exists.
pub fn resolve_firmware(image: Option<&str>) -> io::Result<std::path::PathBuf> {
    if let Some(image) = image {
        let path = std::path::PathBuf::from(image);
        return if path.is_file() {
            Ok(path)
        } else {
            Err(io::Error::new(
                io::ErrorKind::NotFound,
                format!("no firmware image at {image}"),
            ))
        };
    }
    let candidates = firmware_candidates();
    if let Some(found) = candidates.iter().find(|p| p.is_file()) {
        return Ok(found.clone());
    }
    let tried: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
    Err(io::Error::new(
        io::ErrorKind::NotFound,
        format!(
            "no firmware image (looked at {}{}); build it with `cd firmware && cargo build --release`, or name it with qemu:IMAGE or MINTIME_FIRMWARE=IMAGE",
            tried.join(", "),
            if std::env::var_os("MINTIME_FIRMWARE").is_some() {
                ", from MINTIME_FIRMWARE"
            } else {
                ""
            }
        ),
    ))
}

impl QemuBoard {
    /// Starts QEMU with `image` and its UART0 on a free loopback port;
    /// returns the process and the port.
    pub fn start(image: &std::path::Path, realtime: bool) -> io::Result<(Self, u16)> {
        use std::io::Read;
        use std::os::unix::process::CommandExt;
        let port = std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port();
        let parent = std::process::id();
        let mut command = std::process::Command::new("qemu-system-arm");
        command
            .args(["-machine", "mps2-an386", "-cpu", "cortex-m4"])
            .args([
                "-icount",
                &format!(
                    "shift={QEMU_ICOUNT_SHIFT},sleep={}",
                    if realtime { "on" } else { "off" }
                ),
            ])
            .args(["-semihosting-config", "enable=on,target=native"])
            .args(["-display", "none", "-monitor", "none"])
            .arg("-serial")
            .arg(format!("tcp:127.0.0.1:{port},server=on,wait=on,nodelay=on"))
            .arg("-kernel")
            .arg(image)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped());
        // SAFETY: the closure runs in the forked child before exec and
        // calls only async-signal-safe functions (prctl, getppid).
        unsafe {
            command.pre_exec(move || {
                // The child is killed when the thread that forked it (the
                // main thread) ends, however mintime ends.
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(io::Error::last_os_error());
                }
                // The parent may have died before the prctl took effect.
                if libc::getppid() as u32 != parent {
                    return Err(io::Error::other("mintime exited while QEMU started"));
                }
                Ok(())
            });
        }
        let mut child = command
            .spawn()
            .map_err(|e| io::Error::new(e.kind(), format!("starting qemu-system-arm: {e}")))?;
        let stderr = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        if let Some(mut pipe) = child.stderr.take() {
            let keep = stderr.clone();
            std::thread::spawn(move || {
                let mut buf = [0u8; 512];
                while let Ok(n @ 1..) = pipe.read(&mut buf) {
                    let mut kept = keep.lock().unwrap_or_else(|e| e.into_inner());
                    kept.extend_from_slice(&buf[..n]);
                    let excess = kept.len().saturating_sub(QEMU_STDERR_KEEP);
                    kept.drain(..excess);
                }
            });
        }
        Ok((Self { child, stderr }, port))
    }

    /// What QEMU wrote to its stderr (the last [`QEMU_STDERR_KEEP`]
    /// bytes), and its exit status if it has exited: for the message of a
    /// failed run.
    pub fn diagnostics(&mut self) -> Option<String> {
        let exited = self.child.try_wait().ok().flatten();
        let text = String::from_utf8_lossy(&self.stderr.lock().unwrap_or_else(|e| e.into_inner()))
            .trim()
            .replace('\n', " | ");
        match (exited, text.is_empty()) {
            (None, true) => None,
            (Some(status), true) => Some(format!(
                "QEMU exited ({status}) and wrote nothing to stderr"
            )),
            (None, false) => Some(format!("QEMU's stderr: {text}")),
            (Some(status), false) => Some(format!("QEMU exited ({status}); its stderr: {text}")),
        }
    }
}

/// Default baud rate of `serial:PATH`.
pub const DEFAULT_BAUD: u32 = 115_200;

impl FromStr for PlantSpec {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let t = text.trim();
        match t {
            "sim" => return Ok(PlantSpec::Sim),
            "mock" => return Ok(PlantSpec::Mock),
            "virtual" => return Ok(PlantSpec::Virtual),
            _ => {}
        }
        if let Some(rest) = t.strip_prefix("serial:") {
            let (path, baud) = match rest.rsplit_once(',') {
                Some((p, b)) => {
                    let baud: u32 = b
                        .trim()
                        .parse()
                        .map_err(|_| format!("'{b}' is not a baud rate"))?;
                    if baud == 0 {
                        return Err("the baud rate must be positive".into());
                    }
                    (p, baud)
                }
                None => (rest, DEFAULT_BAUD),
            };
            if path.is_empty() {
                return Err("serial: needs a device path, e.g. serial:/dev/ttyACM0".into());
            }
            return Ok(PlantSpec::Serial {
                path: path.into(),
                baud,
            });
        }
        if let Some(addr) = t.strip_prefix("tcp:") {
            if !addr.contains(':') {
                return Err("tcp: needs HOST:PORT, e.g. tcp:127.0.0.1:4000".into());
            }
            return Ok(PlantSpec::Tcp { addr: addr.into() });
        }
        for (prefix, realtime) in [("qemu-realtime", true), ("qemu", false)] {
            if t == prefix {
                return Ok(PlantSpec::Qemu {
                    image: None,
                    realtime,
                });
            }
            if let Some(image) = t.strip_prefix(prefix).and_then(|r| r.strip_prefix(':')) {
                return Ok(PlantSpec::Qemu {
                    image: Some(image.into()),
                    realtime,
                });
            }
        }
        Err(format!(
            "unknown plant '{t}' (expected sim, mock, virtual, serial:PATH[,BAUD], tcp:HOST:PORT, qemu[:IMAGE] or qemu-realtime[:IMAGE])"
        ))
    }
}

impl fmt::Display for PlantSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlantSpec::Sim => write!(f, "sim"),
            PlantSpec::Mock => write!(f, "mock"),
            PlantSpec::Virtual => write!(f, "virtual"),
            PlantSpec::Serial { path, baud } => write!(f, "serial:{path},{baud}"),
            PlantSpec::Tcp { addr } => write!(f, "tcp:{addr}"),
            PlantSpec::Qemu { image, realtime } => {
                write!(f, "{}", if *realtime { "qemu-realtime" } else { "qemu" })?;
                match image {
                    Some(i) => write!(f, ":{i}"),
                    None => Ok(()),
                }
            }
        }
    }
}

/// `--faults`: the mock link's fault injection, applied independently in
/// both directions with a generator seeded by `--seed`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Faults {
    /// Probability per frame that one to three of its bits flip.
    pub flip: f64,
    /// Probability per byte that one of its bits flips (a bit error rate:
    /// `0.01` corrupts most frames of a few hundred bytes).
    pub byteflip: f64,
    /// Probability per byte that it is lost.
    pub lose: f64,
    /// Probability per frame that it is dropped whole.
    pub drop: f64,
    /// Probability per frame that it arrives twice.
    pub dup: f64,
    /// Probability per frame that it is held back for a random time (up to
    /// three response timeouts), so that later frames overtake it.
    pub delay: f64,
    /// How many disconnects to inject, each after a random number (6 to
    /// 60) of the host's frames: during a trial.
    pub disconnect: u32,
}

impl Faults {
    /// No faults.
    pub const NONE: Faults = Faults {
        flip: 0.0,
        byteflip: 0.0,
        lose: 0.0,
        drop: 0.0,
        dup: 0.0,
        delay: 0.0,
        disconnect: 0,
    };

    /// Whether any fault is on.
    pub fn any(&self) -> bool {
        *self != Faults::NONE
    }
}

impl FromStr for Faults {
    type Err = String;

    /// `none`, or `KEY=VALUE` pairs separated by commas, keys `flip`,
    /// `byteflip`, `lose`, `drop`, `dup`, `delay` (probabilities) and
    /// `disconnect` (a count).
    fn from_str(text: &str) -> Result<Self, String> {
        let mut f = Faults::NONE;
        let t = text.trim();
        if t.is_empty() || t == "none" {
            return Ok(f);
        }
        for part in t.split(',') {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| format!("'{part}': expected KEY=VALUE"))?;
            let (key, value) = (key.trim(), value.trim());
            if key == "disconnect" {
                f.disconnect = value
                    .parse()
                    .map_err(|_| format!("disconnect: '{value}' is not a count"))?;
                continue;
            }
            let p = crate::number::parse_finite(value).map_err(|e| format!("{key}: {e}"))?;
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{key}: {p} is not a probability in [0, 1]"));
            }
            match key {
                "flip" => f.flip = p,
                "byteflip" => f.byteflip = p,
                "lose" => f.lose = p,
                "drop" => f.drop = p,
                "dup" => f.dup = p,
                "delay" => f.delay = p,
                _ => {
                    return Err(format!(
                        "unknown fault '{key}' (expected flip, byteflip, lose, drop, dup, delay, disconnect)"
                    ))
                }
            }
        }
        Ok(f)
    }
}

impl fmt::Display for Faults {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.any() {
            return write!(f, "none");
        }
        write!(
            f,
            "flip={},byteflip={},lose={},drop={},dup={},delay={},disconnect={}",
            self.flip, self.byteflip, self.lose, self.drop, self.dup, self.delay, self.disconnect
        )
    }
}

/// What a board is told of the experiment's plant: its [`PlantSetup`]
/// and, for a model file's plant, the compiled model to send before it
/// (postcard bytes, [`encode_model`]; the set-up names them by their
/// CRC-32). Any other plant is the built-in acrobot, the boards' one
/// built-in.
pub fn board_plant(experiment: &Experiment) -> Result<(PlantSetup, Option<Vec<u8>>), CliError> {
    let plant = experiment.plant_model()?;
    let Some(compiled) = plant.compiled() else {
        return Ok((acrobot_setup(experiment)?, None));
    };
    let too_large = |what: String| {
        CliError::Usage(format!(
            "the model {} is too large for a board: {what}",
            plant.name()
        ))
    };
    let instructions = compiled.tape().len();
    if instructions > MAX_MODEL_INSTRUCTIONS {
        return Err(too_large(format!(
            "{instructions} tape instructions, a board holds at most {MAX_MODEL_INSTRUCTIONS}"
        )));
    }
    let mut buf = vec![0u8; MAX_MODEL_BYTES];
    let bytes = encode_model(compiled, &mut buf)
        .map_err(|_| {
            too_large(format!(
                "its compiled form exceeds the {MAX_MODEL_BYTES} bytes a board takes"
            ))
        })?
        .to_vec();
    let (x0, _) = plant
        .task(&experiment.plant_params)
        .map_err(CliError::core("the plant's task"))?;
    let setup = PlantSetup {
        model: PlantModel::Compiled {
            crc: model_crc(&bytes),
        },
        params: heapless::Vec::from_slice(&experiment.plant_params)
            .map_err(|_| CliError::Usage("too many plant parameters for a board".into()))?,
        x0: heapless::Vec::from_slice(&x0)
            .map_err(|_| CliError::Usage("too many plant states for a board".into()))?,
        period: experiment.period,
        noise: experiment.noise,
        seed: experiment.seed,
    };
    Ok((setup, Some(bytes)))
}

/// The [`PlantSetup`] a board needs for the experiment's plant
/// ([`board_plant`], without the compiled model it may need first).
pub fn plant_setup(experiment: &Experiment) -> Result<PlantSetup, CliError> {
    Ok(board_plant(experiment)?.0)
}

/// The set-up of the built-in acrobot.
fn acrobot_setup(experiment: &Experiment) -> Result<PlantSetup, CliError> {
    let mut params = heapless::Vec::new();
    for v in acrobot_param_list(&experiment.acrobot_plant()?) {
        let _ = params.push(v); // 10 ≤ MAX_PARAMS
    }
    let mut x0 = heapless::Vec::new();
    for v in acrobot::x0::<f64>().iter() {
        let _ = x0.push(*v);
    }
    Ok(PlantSetup {
        model: PlantModel::builtin("acrobot").expect("a short name"),
        params,
        x0,
        period: experiment.period,
        noise: experiment.noise,
        seed: experiment.seed,
    })
}

/// The board of `--plant virtual`: the firmware's real-time tasks
/// ([`mintime_board::VirtualPlant`]: the executor on 25 MHz counts, the
/// sampler, the plant in `f32`) in a zero-latency loop, for models of up
/// to [`MAX_STATES`] states and `R` inputs.
pub type VirtualBoard<const R: usize> =
    Board<mintime_board::VirtualPlant<MAX_STATES, R, CAPACITY, SAMPLES>, CAPACITY>;

/// The timer clock of [`VirtualBoard`]: the firmware's (the AN386's 25 MHz).
pub const VIRTUAL_CLOCK_HZ: u32 = 25_000_000;

/// A boxed [`VirtualBoard`] for models of `inputs` inputs.
pub fn virtual_board(inputs: usize) -> Result<Box<dyn ByteBoard>, CliError> {
    fn boxed<const R: usize>() -> Result<Box<dyn ByteBoard>, CliError> {
        let plant = mintime_board::VirtualPlant::new(VIRTUAL_CLOCK_HZ)
            .map_err(CliError::core("the virtual board"))?;
        Ok(Box::new(VirtualBoard::<R>::new(plant)))
    }
    match inputs {
        1 => boxed::<1>(),
        2 => boxed::<2>(),
        _ => Err(CliError::Usage(format!(
            "the virtual board runs models of 1 or 2 inputs, not {inputs}"
        ))),
    }
}

/// `plant` as a [`crate::learning::TrialPlant`] measuring `states` states.
fn measured<P>(plant: P, states: usize) -> Result<Box<dyn crate::learning::TrialPlant>, CliError>
where
    P: mintime_core::learn::Plant<1, CAPACITY, SAMPLES>
        + mintime_core::learn::Plant<2, CAPACITY, SAMPLES>
        + mintime_core::learn::Plant<3, CAPACITY, SAMPLES>
        + mintime_core::learn::Plant<4, CAPACITY, SAMPLES>
        + mintime_core::learn::Plant<5, CAPACITY, SAMPLES>
        + mintime_core::learn::Plant<6, CAPACITY, SAMPLES>
        + mintime_core::learn::Plant<7, CAPACITY, SAMPLES>
        + mintime_core::learn::Plant<8, CAPACITY, SAMPLES>
        + 'static,
{
    use crate::learning::Measured;
    const _: () = assert!(MAX_STATES == 8, "one arm per number of states");
    Ok(match states {
        1 => Box::new(Measured::<_, 1>::new(plant)),
        2 => Box::new(Measured::<_, 2>::new(plant)),
        3 => Box::new(Measured::<_, 3>::new(plant)),
        4 => Box::new(Measured::<_, 4>::new(plant)),
        5 => Box::new(Measured::<_, 5>::new(plant)),
        6 => Box::new(Measured::<_, 6>::new(plant)),
        7 => Box::new(Measured::<_, 7>::new(plant)),
        8 => Box::new(Measured::<_, 8>::new(plant)),
        n => {
            return Err(CliError::Usage(format!(
                "a board measures 1 to {MAX_STATES} states, not {n}"
            )))
        }
    })
}

/// A plant of `--plant`, and the link statistics when it has a link.
pub struct BuiltPlant {
    /// The plant.
    pub plant: Box<dyn crate::learning::TrialPlant>,
    /// The link's statistics (shared with the plant).
    pub stats: Option<std::sync::Arc<std::sync::Mutex<LinkStats>>>,
    /// The QEMU process behind `--plant qemu` (shut down on drop).
    pub qemu: Option<QemuBoard>,
    /// How the board kept time in each trial (a link's plant only).
    pub timing: Option<std::sync::Arc<std::sync::Mutex<Vec<mintime_board::protocol::Timing>>>>,
}

/// Builds the plant `spec` names for `experiment`; `faults` apply to the
/// mock link only; a link's long waits are reported to `progress`.
pub fn build_plant(
    spec: &PlantSpec,
    faults: &Faults,
    experiment: &Experiment,
    progress: Option<plant::Progress>,
) -> Result<BuiltPlant, CliError> {
    if faults.any() && !matches!(spec, PlantSpec::Mock | PlantSpec::Virtual) {
        return Err(CliError::Usage(
            "--faults applies to --plant mock and virtual only".into(),
        ));
    }
    if *spec == PlantSpec::Sim {
        return Ok(BuiltPlant {
            plant: Box::new(crate::learning::RegistryPlant::new(experiment)?),
            stats: None,
            qemu: None,
            timing: None,
        });
    }
    let (setup, model) = board_plant(experiment)?;
    if model.is_some() && *spec == PlantSpec::Mock {
        return Err(CliError::Usage(
            "--plant mock runs the built-in acrobot (in f64); a model file's plant runs on \
             --plant virtual, serial, tcp or qemu (in f32)"
                .into(),
        ));
    }
    let states = experiment.plant_model()?.states().len();
    let link_error = |what: &str, e: io::Error| CliError::State(format!("{what}: {e}"));
    let mut progress = progress;
    let mut boxed = |plant: LinkPlant<Box<dyn Link>>| -> Result<BuiltPlant, CliError> {
        let mut plant = match &model {
            Some(bytes) => plant.with_model(bytes.clone()),
            None => plant,
        };
        if let Some(p) = progress.take() {
            plant.on_progress(p);
        }
        let stats = Some(plant.stats_handle());
        let timing = Some(plant.timing_handle());
        Ok(BuiltPlant {
            plant: measured(plant, states)?,
            stats,
            qemu: None,
            timing,
        })
    };
    Ok(match spec {
        PlantSpec::Sim => unreachable!("built above"),
        PlantSpec::Mock => {
            let options = LinkOptions::mock();
            let link = MockLink::spawn(acrobot_board(), *faults, experiment.seed, &options)
                .map_err(|e| link_error("starting the mock board", e))?;
            boxed(LinkPlant::new(Box::new(link), setup, options))?
        }
        PlantSpec::Virtual => {
            let options = LinkOptions::mock();
            let board = virtual_board(experiment.plant_model()?.inputs())?;
            let link = MockLink::spawn(board, *faults, experiment.seed, &options)
                .map_err(|e| link_error("starting the virtual board", e))?;
            boxed(LinkPlant::new(Box::new(link), setup, options))?
        }
        PlantSpec::Serial { path, baud } => {
            let link = SerialLink::open(path, *baud)
                .map_err(|e| link_error(&format!("opening {path}"), e))?;
            boxed(LinkPlant::new(Box::new(link), setup, LinkOptions::serial()))?
        }
        PlantSpec::Tcp { addr } => {
            let link = TcpLink::connect(addr)
                .map_err(|e| link_error(&format!("connecting to {addr}"), e))?;
            boxed(LinkPlant::new(Box::new(link), setup, LinkOptions::serial()))?
        }
        PlantSpec::Qemu { image, realtime } => {
            let image = resolve_firmware(image.as_deref())
                .map_err(|e| CliError::Usage(format!("--plant qemu: {e}")))?;
            let (mut qemu, port) =
                QemuBoard::start(&image, *realtime).map_err(|e| link_error("starting QEMU", e))?;
            // QEMU opens its server socket a moment after it starts.
            let addr = format!("127.0.0.1:{port}");
            let mut link = None;
            for _ in 0..100 {
                match TcpLink::connect(&addr) {
                    Ok(l) => {
                        link = Some(l);
                        break;
                    }
                    Err(_) => std::thread::sleep(std::time::Duration::from_millis(50)),
                }
            }
            let link = link.ok_or_else(|| {
                CliError::State(format!(
                    "QEMU did not open {addr} within 5 s{}",
                    qemu.diagnostics()
                        .map_or(String::new(), |d| format!(" ({d})"))
                ))
            })?;
            let mut built = boxed(LinkPlant::new(Box::new(link), setup, LinkOptions::serial()))?;
            built.qemu = Some(qemu);
            built
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plant_and_fault_specs_parse() {
        assert_eq!("sim".parse::<PlantSpec>().unwrap(), PlantSpec::Sim);
        assert_eq!("mock".parse::<PlantSpec>().unwrap(), PlantSpec::Mock);
        assert_eq!(
            "serial:/dev/ttyACM0".parse::<PlantSpec>().unwrap(),
            PlantSpec::Serial {
                path: "/dev/ttyACM0".into(),
                baud: DEFAULT_BAUD
            }
        );
        assert_eq!(
            "serial:/dev/ttyUSB1,921600".parse::<PlantSpec>().unwrap(),
            PlantSpec::Serial {
                path: "/dev/ttyUSB1".into(),
                baud: 921_600
            }
        );
        assert_eq!(
            "tcp:127.0.0.1:4000".parse::<PlantSpec>().unwrap(),
            PlantSpec::Tcp {
                addr: "127.0.0.1:4000".into()
            }
        );
        for bad in [
            "",
            "board",
            "serial:",
            "serial:/dev/x,fast",
            "serial:/dev/x,0",
            "tcp:4000",
        ] {
            assert!(bad.parse::<PlantSpec>().is_err(), "{bad}");
        }
        let spec = "serial:/dev/x,9600".parse::<PlantSpec>().unwrap();
        assert_eq!(spec.to_string().parse::<PlantSpec>().unwrap(), spec);
        for (text, image, realtime) in [
            ("qemu", None, false),
            ("qemu:/x/fw", Some("/x/fw"), false),
            ("qemu-realtime", None, true),
            ("qemu-realtime:fw", Some("fw"), true),
        ] {
            let spec = text.parse::<PlantSpec>().unwrap();
            assert_eq!(
                spec,
                PlantSpec::Qemu {
                    image: image.map(String::from),
                    realtime
                }
            );
            assert_eq!(spec.to_string(), text);
        }
        assert!("qemux".parse::<PlantSpec>().is_err());

        let f: Faults = "flip=0.01,drop=0.05,dup=0.02,delay=0.02,disconnect=1"
            .parse()
            .unwrap();
        assert_eq!(
            f,
            Faults {
                flip: 0.01,
                drop: 0.05,
                dup: 0.02,
                delay: 0.02,
                disconnect: 1,
                lose: 0.0,
                byteflip: 0.0,
            }
        );
        assert_eq!(f.to_string().parse::<Faults>().unwrap(), f);
        assert_eq!("none".parse::<Faults>().unwrap(), Faults::NONE);
        for bad in [
            "flip",
            "flip=2",
            "flip=nan",
            "jam=0.1",
            "disconnect=-1",
            "drop=0.1,",
        ] {
            assert!(bad.parse::<Faults>().is_err(), "{bad}");
        }
    }
}
