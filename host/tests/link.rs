//! The board link: learning over the mock link (clean and faulty), a
//! serial port through a pseudo-terminal pair, a TCP stream, and the
//! `mintime learn --plant` command line.
//!
//! Every test learns with the exact learner (three trials when nothing
//! fails) and must end with the schedule the direct simulated plant gives,
//! to 1e-9 (in fact bit for bit: every number crosses the link exactly).

use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mintime_board::{Board, ExactPlant};
use mintime_core::learn::{Measurement, Plant, SimulatedPlant};
use mintime_core::models::{acrobot, Acrobot};
use mintime_host::learning::{
    run_session_on, Event, Experiment, LearnReport, LearnerKind, Sched, SessionOptions, CAPACITY,
    SAMPLES,
};
use mintime_host::link::mock::Audit;
use mintime_host::link::{
    acrobot_board, plant_setup, serve, Faults, Link, LinkOptions, LinkPlant, LinkStats, MockLink,
    SerialLink, TcpLink,
};
use serde_json::Value;

fn options() -> SessionOptions {
    SessionOptions {
        trials: 30,
        retries: 3,
        state: None,
    }
}

fn direct(experiment: &Experiment) -> LearnReport {
    direct_with(experiment, &options())
}

fn direct_with(experiment: &Experiment, options: &SessionOptions) -> LearnReport {
    let mut plant = SimulatedPlant::<_, 4, 1>::new(
        Acrobot::new(experiment.acrobot_plant().unwrap()).unwrap(),
        acrobot::x0(),
        experiment.period,
        experiment.noise,
        experiment.seed,
    )
    .unwrap();
    run_session_on::<_, 4>(experiment, &mut plant, options, &mut |_| {}).unwrap()
}

fn assert_same(a: &LearnReport, b: &LearnReport, what: &str) -> f64 {
    assert!(a.converged && b.converged, "{what}: not converged");
    assert_eq!(a.intervals.len(), b.intervals.len(), "{what}");
    let worst = a
        .intervals
        .iter()
        .zip(&b.intervals)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-9, "{what}: schedules differ by {worst}");
    worst
}

fn mock_plant(faults: Faults, seed: u64, experiment: &Experiment) -> LinkPlant<MockLink> {
    let opts = LinkOptions::mock();
    let link = MockLink::spawn(acrobot_board(), faults, seed, &opts).unwrap();
    LinkPlant::new(link, plant_setup(experiment).unwrap(), opts)
}

#[test]
fn a_clean_mock_link_learns_what_the_direct_plant_does() {
    let experiment = Experiment::paper(LearnerKind::Exact);
    let started = Instant::now();
    let reference = direct(&experiment);
    let t_direct = started.elapsed();
    let mut plant = mock_plant(Faults::NONE, 1, &experiment);
    let started = Instant::now();
    let report = run_session_on::<_, 4>(&experiment, &mut plant, &options(), &mut |_| {}).unwrap();
    let t_mock = started.elapsed();
    assert_same(&reference, &report, "clean mock link");
    assert_eq!(report.intervals, reference.intervals, "bit for bit");
    assert_eq!(report.trials, reference.trials);
    assert_eq!(report.failed_trials, 0);
    let stats = plant.stats();
    let audit = plant.link().audit();
    eprintln!(
        "clean: {} trials, direct {t_direct:?}, mock {t_mock:?}\n{stats:?}\n{audit:?}",
        report.trials
    );
    assert_eq!(stats.frames_rejected + stats.timeouts + stats.resends, 0);
    assert_eq!(stats.trials as usize, report.trials);
    assert_eq!(
        (audit.host_accepted_corrupt, audit.board_accepted_corrupt),
        (0, 0)
    );
}

/// One row of the fault matrix.
struct Row {
    name: &'static str,
    report: LearnReport,
    stats: LinkStats,
    audit: Audit,
    failed: usize,
    worst: f64,
    wall: Duration,
}

fn faulty_run(name: &'static str, spec: &str, seed: u64, reference: &LearnReport) -> Row {
    let experiment = Experiment::paper(LearnerKind::Exact);
    let faults: Faults = spec.parse().unwrap();
    let mut plant = mock_plant(faults, seed, &experiment);
    let mut failed = 0;
    let started = Instant::now();
    let report = run_session_on::<_, 4>(&experiment, &mut plant, &options(), &mut |e| {
        if let Event::Failed(f) = e {
            eprintln!(
                "{name}: trial {} attempt {} failed: {}",
                f.trial, f.attempt, f.reason
            );
            failed += 1;
        }
    })
    .unwrap_or_else(|e| panic!("{name}: {e}; link failures {:?}", plant.failures()));
    let wall = started.elapsed();
    let worst = assert_same(reference, &report, name);
    let audit = plant.link().audit();
    assert_eq!(
        (audit.host_accepted_corrupt, audit.board_accepted_corrupt),
        (0, 0),
        "{name}: a corrupted frame was accepted: {audit:?}"
    );
    Row {
        name,
        report,
        stats: plant.stats(),
        audit,
        failed,
        worst,
        wall,
    }
}

/// Each fault alone, then all together: learning converges to the direct
/// plant's schedule, and no corrupted frame is ever accepted.
#[test]
fn learning_survives_the_fault_matrix() {
    let experiment = Experiment::paper(LearnerKind::Exact);
    let reference = direct(&experiment);
    let cases = [
        ("1% frames with bit flips", "flip=0.01"),
        ("1% bytes with a bit flip", "byteflip=0.01"),
        ("0.2% lost bytes", "lose=0.002"),
        ("5% dropped frames", "drop=0.05"),
        ("5% duplicated frames", "dup=0.05"),
        ("5% delayed frames", "delay=0.05"),
        ("one disconnect mid-trial", "disconnect=1"),
        (
            "all but byteflip",
            "flip=0.01,lose=0.002,drop=0.05,dup=0.02,delay=0.02,disconnect=1",
        ),
    ];
    let rows: Vec<Row> = cases
        .iter()
        .enumerate()
        .map(|(i, (name, spec))| faulty_run(name, spec, 21 + i as u64, &reference))
        .collect();
    eprintln!(
        "\n{:<26} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>5} {:>5} {:>5} {:>6} {:>6} {:>4} {:>4} {:>8} {:>7}",
        "faults", "h.sent", "h.acc", "h.rej", "stale", "b.sent", "b.acc", "b.bad", "t/o", "rsnd",
        "flips", "corr", "runs", "fail", "max diff", "wall"
    );
    for r in &rows {
        let bad_at_board = r.audit.host_sent - r.audit.board_accepted.min(r.audit.host_sent);
        eprintln!(
            "{:<26} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>5} {:>5} {:>5} {:>6} {:>6} {:>4} {:>4} {:>8.1e} {:>6.2}s",
            r.name,
            r.stats.frames_sent,
            r.stats.frames_accepted,
            r.stats.frames_rejected,
            r.stats.frames_stale,
            r.audit.board_sent,
            r.audit.board_accepted,
            bad_at_board,
            r.stats.timeouts,
            r.stats.resends,
            r.audit.to_board.flipped_bits + r.audit.to_host.flipped_bits,
            r.audit.to_board.corrupted + r.audit.to_host.corrupted,
            r.stats.runs,
            r.failed,
            r.worst,
            r.wall.as_secs_f64(),
        );
        assert_eq!(r.report.trials, reference.trials, "{}", r.name);
    }
    let by = |name: &str| rows.iter().find(|r| r.name.starts_with(name)).unwrap();
    // Each fault did happen, and was dealt with by the mechanism meant for
    // it.
    for name in ["1% frames", "1% bytes", "0.2%"] {
        assert!(by(name).stats.frames_rejected > 0, "{name}");
    }
    assert!(by("5% dropped").stats.timeouts > 0);
    assert!(by("5% duplicated").stats.frames_stale > 0);
    assert!(by("5% delayed").audit.to_host.delayed + by("5% delayed").audit.to_board.delayed > 0);
    let cut = by("one disconnect");
    assert_eq!(cut.audit.disconnects, 1);
    assert!(
        cut.stats.reconnects >= 1 && cut.stats.sessions >= 2,
        "{:?}",
        cut.stats
    );
    assert!(
        cut.stats.runs > cut.report.trials as u64,
        "the cut trial is run again"
    );
    assert_eq!(by("all").audit.disconnects, 1);
}

#[test]
fn the_paper_learner_over_a_clean_mock_link() {
    let experiment = Experiment::paper(LearnerKind::Paper);
    let options = SessionOptions {
        trials: 3000,
        ..options()
    };
    let reference = direct_with(&experiment, &options);
    let mut plant = mock_plant(Faults::NONE, 2, &experiment);
    let report = run_session_on::<_, 4>(&experiment, &mut plant, &options, &mut |_| {}).unwrap();
    assert_same(&reference, &report, "paper learner");
    assert_eq!(report.intervals, reference.intervals);
    assert_eq!(report.trials, reference.trials);
    eprintln!("paper learner: {} trials over the mock link", report.trials);
}

/// A board that cannot be reached fails the trial (never a partial
/// measurement); the session stops with its state saved and resumes over
/// a working link to the same result.
#[test]
fn an_unreachable_board_fails_the_trial_and_the_session_resumes() {
    let experiment = Experiment::paper(LearnerKind::Exact);
    let reference = direct(&experiment);
    let state = std::env::temp_dir().join(format!("mintime-link-{}-dead", std::process::id()));
    let _ = std::fs::remove_file(&state);
    let opts = SessionOptions {
        state: Some(state.clone()),
        ..options()
    };
    // Trial 0 goes through, then every host frame is dropped.
    let mut plant = mock_plant(Faults::NONE, 3, &experiment);
    run_session_on::<_, 4>(
        &experiment,
        &mut plant,
        &SessionOptions {
            trials: 1,
            ..opts.clone()
        },
        &mut |_| {},
    )
    .unwrap();
    let quick = LinkOptions {
        retries: 2,
        attempts: 2,
        ..LinkOptions::mock()
    };
    let dead = MockLink::spawn(acrobot_board(), "drop=1".parse().unwrap(), 4, &quick).unwrap();
    let mut plant = LinkPlant::new(dead, plant_setup(&experiment).unwrap(), quick);
    let mut m = Box::new(Measurement::<4, SAMPLES>::new());
    let schedule = Sched::from_signed(&acrobot::PAPER_LEARNED).unwrap();
    let err = Plant::<4, CAPACITY, SAMPLES>::run(&mut plant, 1, &schedule, &mut m).unwrap_err();
    // A board that has never answered on this link: named, and final
    // (one attempt, not `attempts`).
    assert!(
        err.to_string()
            .contains("the board never answered (not a byte"),
        "{err}"
    );
    assert_eq!(plant.stats().sessions, 1);
    assert!(m.is_empty(), "a failed trial leaves no measurement");
    let err = run_session_on::<_, 4>(&experiment, &mut plant, &opts, &mut |_| {}).unwrap_err();
    let message = err.to_string();
    assert!(
        message.contains("trial 1: plant unreachable") && message.contains("(trials recorded: 1)"),
        "{message}"
    );
    assert_eq!(plant.stats().sessions, 2, "run_session does not retry it");
    let mut plant = mock_plant(Faults::NONE, 5, &experiment);
    let resumed = run_session_on::<_, 4>(&experiment, &mut plant, &opts, &mut |_| {}).unwrap();
    assert_same(&reference, &resumed, "resumed");
    assert_eq!(resumed.trials_this_run, reference.trials - 1);
    let _ = std::fs::remove_file(&state);
}

/// A schedule the board cannot hold is refused at once (no retries: it
/// would be refused again).
#[test]
fn a_schedule_beyond_the_board_s_capacity_is_refused() {
    let experiment = Experiment::paper(LearnerKind::Exact);
    let small = Box::new(Board::<ExactPlant<Acrobot<f64>, 4, 1, 1024>, 4>::new(
        ExactPlant::new(),
    ));
    let opts = LinkOptions::mock();
    let link = MockLink::spawn(small, Faults::NONE, 6, &opts).unwrap();
    let mut plant = LinkPlant::new(link, plant_setup(&experiment).unwrap(), opts);
    let mut m = Box::new(Measurement::<4, SAMPLES>::new());
    let schedule = Sched::from_signed(&acrobot::PAPER_LEARNED).unwrap();
    let err = Plant::<4, CAPACITY, SAMPLES>::run(&mut plant, 0, &schedule, &mut m).unwrap_err();
    assert!(err.to_string().contains("capacity"), "{err}");
    assert_eq!(plant.stats().failed_attempts, 1);
    let short = Sched::from_signed(&[-0.5, 1.0, -0.5]).unwrap();
    Plant::<4, CAPACITY, SAMPLES>::run(&mut plant, 0, &short, &mut m).unwrap();
    m.validate(2.0).unwrap();
}

/// Serves the mock board's service on the master side of a pseudo-terminal
/// pair until dropped; the slave's path is the "serial port".
struct PtyBoard {
    path: String,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    _slave: serialport::TTYPort,
}

impl PtyBoard {
    fn start() -> Self {
        use serialport::SerialPort;
        let (mut master, slave) = serialport::TTYPort::pair().unwrap();
        // The slave end stays open (so that the master does not see a
        // hang-up) but is never read: the link opens the path itself (and
        // takes its exclusive lock: this end holds none).
        let path = slave.name().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .stack_size(8 << 20)
            .spawn(move || {
                master.set_timeout(Duration::from_millis(20)).unwrap();
                let mut board = acrobot_board();
                while !flag.load(Ordering::Relaxed) {
                    // A read error (EIO while no one has the slave open) is
                    // not the end: the link may re-open it.
                    if serve(&mut master, board.as_mut(), &flag).is_err() {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                }
            })
            .unwrap();
        Self {
            path,
            stop,
            thread: Some(thread),
            _slave: slave,
        }
    }
}

impl Drop for PtyBoard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[test]
fn the_serial_link_works_through_a_pseudo_terminal_pair() {
    let experiment = Experiment::paper(LearnerKind::Exact);
    let reference = direct(&experiment);
    let board = PtyBoard::start();
    let link = SerialLink::open(&board.path, 115_200).unwrap();
    assert!(link.describe().contains(&board.path));
    let mut plant = LinkPlant::new(
        link,
        plant_setup(&experiment).unwrap(),
        LinkOptions::serial(),
    );
    let report = run_session_on::<_, 4>(&experiment, &mut plant, &options(), &mut |_| {}).unwrap();
    assert_same(&reference, &report, "serial through a pty");
    assert_eq!(report.intervals, reference.intervals);
    let stats = plant.stats();
    assert_eq!(stats.frames_rejected, 0, "{stats:?}");
    eprintln!("pty: {stats:?}");
}

#[test]
fn the_tcp_link_reaches_a_board_on_a_local_port_and_reconnects() {
    let experiment = Experiment::paper(LearnerKind::Exact);
    let reference = direct(&experiment);
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let server = std::thread::spawn(move || {
        let mut board = acrobot_board();
        // Two connections: the first is cut by the board after a trial's
        // worth of frames, the second serves to the end.
        for (n, stream) in listener.incoming().enumerate() {
            let mut stream = stream.unwrap();
            stream
                .set_read_timeout(Some(Duration::from_millis(20)))
                .unwrap();
            if n == 0 {
                let mut cut = CutAfter {
                    inner: stream,
                    left: 4000,
                };
                let _ = serve(&mut cut, board.as_mut(), &flag);
                continue;
            }
            let _ = serve(&mut stream, board.as_mut(), &flag);
            break;
        }
    });
    let link = TcpLink::connect(&addr).unwrap();
    let mut plant = LinkPlant::new(
        link,
        plant_setup(&experiment).unwrap(),
        LinkOptions::serial(),
    );
    let report = run_session_on::<_, 4>(&experiment, &mut plant, &options(), &mut |_| {}).unwrap();
    assert_same(&reference, &report, "tcp");
    let stats = plant.stats();
    assert!(stats.reconnects >= 1, "{stats:?}");
    drop(plant);
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap();
}

/// A stream that fails after `left` bytes were read from it.
struct CutAfter {
    inner: std::net::TcpStream,
    left: usize,
}

impl std::io::Read for CutAfter {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.left == 0 {
            return Err(std::io::Error::other("cut"));
        }
        let room = buf.len().min(self.left);
        let n = self.inner.read(&mut buf[..room])?;
        self.left -= n;
        Ok(n)
    }
}

impl std::io::Write for CutAfter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

fn mintime(args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_mintime"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn mintime_learn_over_the_mock_link_and_a_serial_port() {
    let base = ["learn", "--learner", "exact", "--json"];
    let sim = mintime(&base);
    let mut args = base.to_vec();
    args.extend([
        "--plant",
        "mock",
        "--faults",
        "flip=0.01,drop=0.05,dup=0.02,delay=0.02,disconnect=1",
        "--seed",
        "1",
    ]);
    let mock = mintime(&args);
    assert_eq!(mock["intervals"], sim["intervals"]);
    assert_eq!(mock["converged"], true);

    let board = PtyBoard::start();
    let spec = format!("serial:{},115200", board.path);
    let mut args = base.to_vec();
    args.extend(["--plant", &spec]);
    let serial = mintime(&args);
    assert_eq!(serial["intervals"], sim["intervals"]);

    // Usage errors: faults without the mock, an unknown plant.
    for bad in [
        vec!["learn", "--faults", "drop=0.1"],
        vec!["learn", "--plant", "usb"],
        vec!["learn", "--plant", "mock", "--faults", "drop=7"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_mintime"))
            .args(&bad)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
    }
    // A serial port that is not there is a runtime failure.
    let out = Command::new(env!("CARGO_BIN_EXE_mintime"))
        .args(["learn", "--plant", "serial:/dev/mintime-no-such-port"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
}
