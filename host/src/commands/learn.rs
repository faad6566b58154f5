//! `mintime learn`: the paper's learning experiment (eq. 12, Table 1) on a
//! simulated plant or a board (`--plant`, see [`crate::link`]), through
//! [`crate::learning::run_session`].

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use indicatif::{ProgressBar, ProgressStyle};

use mintime_core::learn::{JacobianSource, ModelFit, Optimality};

use crate::cli::{JacobianArg, LearnArgs, LearnerArg};
use crate::error::CliError;
use crate::learning::{
    paper_table, run_session, Event, Experiment, LearnReport, LearnerKind, SessionOptions,
};
use crate::output::{compact, emit};

/// Refuses the paper learner's flags with `--learner exact`, and
/// `--perturbation` without `--jacobian perturbation`.
fn refuse_inapplicable(args: &LearnArgs) -> Result<(), CliError> {
    if args.learner == LearnerArg::Exact {
        for (flag, given) in [
            ("--kr", args.kr.is_some()),
            ("--kn", args.kn.is_some()),
            ("--jacobian", args.jacobian.is_some()),
            ("--perturbation", args.perturbation.is_some()),
        ] {
            if given {
                return Err(CliError::Usage(format!(
                    "{flag} applies to the paper learner only, not to --learner exact"
                )));
            }
        }
    }
    if args.perturbation.is_some() && args.jacobian != Some(JacobianArg::Perturbation) {
        return Err(CliError::Usage(
            "--perturbation applies only with --jacobian perturbation".into(),
        ));
    }
    Ok(())
}

/// `--perturbation`'s default (s).
pub const DEFAULT_PERTURBATION: f64 = 1e-6;

/// The experiment the arguments describe.
pub fn experiment(args: &LearnArgs) -> Result<Experiment, CliError> {
    let learner = match args.learner {
        LearnerArg::Paper => LearnerKind::Paper,
        LearnerArg::Exact => LearnerKind::Exact,
    };
    refuse_inapplicable(args)?;
    let (model, model_file) = match &args.model_file {
        Some(path) => {
            let (m, file) = crate::models::load_file(path)?;
            (m, Some(file))
        }
        None => (crate::models::resolve(&args.model, None)?, None),
    };
    let mut e = Experiment::default_for(model, learner)?;
    e.model_file = model_file;
    use crate::models::with_changes;
    e.model_params =
        with_changes(model, &e.model_params, &args.model_params, "--model-param")?.to_vec();
    // The plant: the model with its documented mismatch, or another
    // model file's nominal values; `--plant-param` changes either.
    let plant = match &args.plant_file {
        Some(path) => {
            let (p, file) = crate::models::load_file(path)?;
            crate::learning::same_dimensions(model, p)
                .map_err(|e| CliError::Usage(format!("--plant-file {}: {e}", path.display())))?;
            e.plant_file = Some(file);
            e.plant_params = p
                .values_with(&[])
                .map_err(CliError::core("the plant file's nominal values"))?
                .to_vec();
            p
        }
        None => model,
    };
    e.plant_params =
        with_changes(plant, &e.plant_params, &args.plant_params, "--plant-param")?.to_vec();
    // The default guess is the model's, for the values given.
    let guess: crate::learning::Sched = model
        .guess(&e.model_params)
        .map_err(CliError::usage("the model's default guess"))?;
    e.initial = (0..guess.inputs())
        .map(|j| guess.signed(j).collect())
        .collect();
    e.gains = (args.kr.unwrap_or(e.gains.0), args.kn.unwrap_or(e.gains.1));
    e.jacobian = match args.jacobian.unwrap_or(JacobianArg::Model) {
        JacobianArg::Model => JacobianSource::Model,
        JacobianArg::Perturbation => JacobianSource::Perturbation {
            step: args.perturbation.unwrap_or(DEFAULT_PERTURBATION),
        },
    };
    // Boards measure their own plant: noise is the simulated plant's.
    if args.noise > 0.0 && !matches!(args.plant, crate::link::PlantSpec::Sim) {
        return Err(CliError::Usage(format!(
            "--noise {}: only the simulated plant (--plant sim) adds measurement noise; a board's samples are its own",
            args.noise
        )));
    }
    if args.plant_lag > 0.0 && !matches!(args.plant, crate::link::PlantSpec::Sim) {
        return Err(CliError::Usage(format!(
            "--plant-lag {}: only the simulated plant (--plant sim) has a lag option; a board's actuators are its own",
            args.plant_lag
        )));
    }
    e.input_lag = args.plant_lag;
    e.noise = args.noise;
    e.seed = args.seed;
    e.period = args.period;
    e.plant_kind = args.plant.to_string();
    e.terminal_tol = args.terminal_tol.unwrap_or(match args.plant {
        crate::link::PlantSpec::Qemu { .. } | crate::link::PlantSpec::Virtual => {
            crate::learning::BOARD_TERMINAL_TOL
        }
        _ => e.terminal_tol,
    });
    // Every setting comes from a flag: a refusal is a usage error.
    e.settings()
        .validate()
        .map_err(CliError::usage("learning settings"))?;
    let initial = e.initial_schedule()?;
    crate::learning::check_samples(&initial, e.period)
        .map_err(|m| CliError::Usage(format!("--period {:e}: {m}", args.period)))?;
    Ok(e)
}

/// On SIGINT (Ctrl-C) or SIGTERM, says where the run's work is and how to
/// resume, then exits with `128 + signal` (QEMU, if any, dies with us by
/// its death signal). The state file is always whole: it is replaced by a
/// rename, so an interruption at any instant leaves the last saved state.
fn report_signals(
    state: Option<std::path::PathBuf>,
    run: Arc<AtomicUsize>,
    bar: Option<ProgressBar>,
) -> Result<(), CliError> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
        .map_err(|e| CliError::State(format!("installing the signal handler: {e}")))?;
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            if let Some(bar) = &bar {
                bar.abandon();
            }
            let name = if signal == SIGINT {
                "SIGINT"
            } else {
                "SIGTERM"
            };
            // No state is written after this (the lock is held to exit),
            // and the one on disk is finished: report what it holds.
            let _no_more_saves = crate::learning::SAVE_LOCK
                .lock()
                .unwrap_or_else(|e| e.into_inner());
            let where_ = match &state {
                Some(path) => match crate::learning::load_state(path) {
                    Ok(Some(saved)) => {
                        crate::learning::saved_where(Some(path), saved.learner.trial)
                    }
                    _ => format!("no state was saved to {} yet", path.display()),
                },
                None => crate::learning::saved_where(None, run.load(Ordering::SeqCst)),
            };
            eprintln!("\nerror: interrupted by {name}; {where_}");
            std::process::exit(128 + signal);
        }
    });
    Ok(())
}

/// Runs the subcommand.
pub fn run(args: &LearnArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let experiment = experiment(args)?;
    if let Some(dir) = &args.plot {
        super::plot::check_plot_dir("--plot", dir)?;
    }
    let options = SessionOptions {
        trials: args.trials,
        retries: args.retries as usize,
        state: args.state.clone(),
    };
    let json = args.output.json;
    let mut io_error = None;
    // A progress bar on the terminal (stderr), whatever stdout is; the
    // trial lines go above it (`suspend`), never onto its line.
    let trials = args.trials;
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = ProgressBar::new(trials as u64);
        bar.set_style(
            ProgressStyle::with_template("[{bar:30}] trial {pos}/{len}  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("#> "),
        );
        bar
    });
    // A link's long waits, on stderr (above the bar).
    let progress: crate::link::plant::Progress = {
        let bar = bar.clone();
        Box::new(move |message: &str| match &bar {
            Some(bar) => bar.println(format!("link: {message}")),
            None => eprintln!("link: {message}"),
        })
    };
    let mut built =
        crate::link::build_plant(&args.plant, &args.faults, &experiment, Some(progress))?;
    let run_trials = Arc::new(AtomicUsize::new(0));
    report_signals(args.state.clone(), run_trials.clone(), bar.clone())?;
    let timing = built.timing.clone();
    let qemu = matches!(args.plant, crate::link::PlantSpec::Qemu { .. });
    // The board's timing of the trial just run (a board over a link).
    let board_line = || -> String {
        let Some(t) = timing
            .as_ref()
            .and_then(|t| t.lock().unwrap_or_else(|e| e.into_inner()).last().copied())
        else {
            return String::new();
        };
        let busy = if qemu {
            format!(
                "{} instructions",
                crate::link::qemu_instructions(t.tick_busy_max_s)
            )
        } else {
            format!("{:.2e} s", t.tick_busy_max_s)
        };
        format!(
            "  board: {} missed, switch error {:.1e} s, busiest tick {busy}",
            t.deadline_misses, t.switch_error_max_s
        )
    };
    let mut observer = |event: &Event| {
        match event {
            Event::Trial(o) => {
                run_trials.fetch_add(1, Ordering::SeqCst);
                if let Some(bar) = &bar {
                    bar.set_position(((o.trial + 1) as u64).min(trials as u64));
                    bar.set_message(format!(
                        "tf {:.6} s  terminal error {:.2e}",
                        o.tf, o.terminal_error
                    ));
                }
            }
            Event::Resumed(n) => {
                if let Some(bar) = &bar {
                    bar.set_position((*n as u64).min(trials as u64));
                }
            }
            Event::Failed(_) => {}
        }
        if json {
            return;
        }
        let line = match event {
            Event::Resumed(n) => format!("resuming after {n} trials\n"),
            Event::Trial(o) => format!(
                "trial {:>4}  intervals {:>2}  tf {:.6} s  terminal error {:.3e}{}{}\n",
                o.trial,
                o.intervals,
                o.tf,
                o.terminal_error_l1,
                if o.converged { "  converged" } else { "" },
                board_line()
            ),
            Event::Failed(f) => format!(
                "trial {:>4}  attempt {} FAILED, not used: {}\n",
                f.trial, f.attempt, f.reason
            ),
        };
        let mut write = || out.write_all(line.as_bytes()).and_then(|()| out.flush());
        let written = match &bar {
            Some(bar) => bar.suspend(write),
            None => write(),
        };
        if let Err(e) = written {
            io_error.get_or_insert(e);
        }
    };
    let session = run_session(&experiment, built.plant.as_mut(), &options, &mut observer);
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let report = match session {
        Ok(report) => report,
        // A board under QEMU that fails: what QEMU said belongs in the message.
        Err(CliError::State(message)) => {
            return Err(CliError::State(
                match built.qemu.as_mut().and_then(|q| q.diagnostics()) {
                    Some(d) => format!("{message} ({d})"),
                    None => message,
                },
            ))
        }
        Err(e) => return Err(e),
    };
    if let Some(e) = io_error {
        return Err(CliError::Io(e));
    }
    for warning in &report.warnings {
        eprintln!("warning: {warning}");
    }
    let mut figures = Vec::new();
    if let Some(dir) = &args.plot {
        figures.extend(super::plot::learning_figures_with(
            &report.history,
            dir,
            &super::plot::LearningReferences {
                true_tf: report.true_tf,
                terminal_tol: Some(experiment.terminal_tol),
            },
        )?);
        // The schedule's figures are drawn for the acrobot (the paper's
        // figures); other models get the learning curves.
        if experiment.model == "acrobot" {
            let learned = crate::learning::Sched::from_signed(&report.intervals)
                .map_err(CliError::core("learned schedule"))?;
            let inst = crate::learning::acrobot_instance(experiment.acrobot_plant()?)?;
            figures.extend(super::plot::schedule_figures::<_, 4, 1>(
                &inst,
                &learned,
                &mintime_core::solver::Settings::default(),
                dir,
                true,
            )?);
        }
    }
    let figure_files = |dir: &std::path::Path| -> Vec<String> {
        figures
            .iter()
            .flat_map(|name| ["svg", "png"].map(|ext| dir.join(format!("{name}.{ext}"))))
            .map(|p| p.display().to_string())
            .collect()
    };
    let board = board_summary(&built, &args.plant);
    if json {
        let mut value = serde_json::to_value(&report)?;
        if let Some(map) = value.as_object_mut() {
            if let Some(b) = &board {
                map.insert("board".into(), serde_json::to_value(b)?);
            }
            if let Some(dir) = &args.plot {
                map.insert("figures".into(), serde_json::to_value(figure_files(dir))?);
            }
        }
        writeln!(out, "{value}")?;
        out.flush()?;
    } else {
        emit(out, json, &report, human_table)?;
    }
    if let (false, Some(b)) = (json, &board) {
        writeln!(
            out,
            "board ({} trials): {} missed deadlines, largest switching error {:.3e} s, busiest 1 ms tick {:.3e} s{}",
            b.trials.len(),
            b.deadline_misses,
            b.max_switch_error_s,
            b.tick_busy_max_s,
            b.tick_instructions_max
                .map_or(String::new(), |n| format!(" ({n} guest instructions)"))
        )?;
    }
    if let (false, Some(stats)) = (json, &built.stats) {
        let s = *stats.lock().unwrap_or_else(|e| e.into_inner());
        writeln!(
            out,
            "link ({}): {} frames sent, {} answers taken, {} refused, {} stale; {} timeouts, {} resends, {} reconnects; {} runs for {} trials",
            args.plant, s.frames_sent, s.frames_accepted, s.frames_rejected, s.frames_stale,
            s.timeouts, s.resends, s.reconnects, s.runs, s.trials
        )?;
    }
    if let (false, Some(dir)) = (json, &args.plot) {
        writeln!(out, "figures written: {}", figure_files(dir).join(", "))?;
    }
    Ok(())
}

/// How a board kept time over a run (`--json`: `board`).
#[derive(serde::Serialize)]
pub struct BoardSummary {
    /// Missed deadlines, all trials.
    pub deadline_misses: u64,
    /// Largest distance of an executed switching instant from the
    /// scheduled one (s).
    pub max_switch_error_s: f64,
    /// Largest busy time of the switch, sample and plant tasks in one 1 ms
    /// tick (s).
    pub tick_busy_max_s: f64,
    /// The same in guest instructions (QEMU only: `-icount shift=6`
    /// makes one instruction 64 ns of guest time).
    pub tick_instructions_max: Option<u64>,
    /// Per trial, as the board reported it.
    pub trials: Vec<BoardTrial>,
}

/// One trial's timing (`--json`: `board.trials`).
#[derive(serde::Serialize)]
pub struct BoardTrial {
    /// The board's report.
    #[serde(flatten)]
    pub timing: mintime_board::protocol::Timing,
    /// `tick_busy_max_s` in guest instructions (QEMU only).
    pub tick_instructions_max: Option<u64>,
}

fn board_summary(
    built: &crate::link::BuiltPlant,
    spec: &crate::link::PlantSpec,
) -> Option<BoardSummary> {
    let timing = built
        .timing
        .as_ref()?
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone();
    let qemu = matches!(spec, crate::link::PlantSpec::Qemu { .. });
    let instructions = |busy: f64| qemu.then(|| crate::link::qemu_instructions(busy));
    let busy = timing.iter().map(|t| t.tick_busy_max_s).fold(0.0, f64::max);
    Some(BoardSummary {
        deadline_misses: timing.iter().map(|t| t.deadline_misses as u64).sum(),
        max_switch_error_s: timing
            .iter()
            .map(|t| t.switch_error_max_s)
            .fold(0.0, f64::max),
        tick_busy_max_s: busy,
        tick_instructions_max: instructions(busy),
        trials: timing
            .into_iter()
            .map(|timing| BoardTrial {
                tick_instructions_max: instructions(timing.tick_busy_max_s),
                timing,
            })
            .collect(),
    })
}

/// A reference figure, or `-` where its solve failed (`warnings`).
fn or_dash(value: Option<f64>, show: impl Fn(f64) -> String) -> String {
    value.map_or_else(|| "-".into(), show)
}

/// Table 1 side by side with ours.
pub fn human_table(r: &LearnReport) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "\n{} learner: {} after {} trials ({} this run, {} failed attempts), {:.2} s\n",
        r.learner,
        if r.converged {
            "converged"
        } else {
            "NOT converged"
        },
        r.trials,
        r.trials_this_run,
        r.failed_trials,
        r.wall_time_s
    ));
    s.push_str(&format!(
        "optimality: {}\n",
        match r.optimality {
            Optimality::Stationary => {
                "stationary (the step below tolerance with intervals to spare over the \
                 terminal constraints; exact learner: the Pontryagin check of the \
                 identified model passed)"
            }
            Optimality::Collapsed => {
                "collapsed (no more free intervals than terminal constraints, so whether \
                 the time is optimal cannot be told)"
            }
            Optimality::Unknown => "unknown",
        }
    ));
    if let Some(t) = &r.noise_test {
        s.push_str(&format!(
            "noise test: χ² = {:.3} {} {:.3} ({} states, σ̂ = {:.2e})\n",
            t.chi2,
            if t.passed { "≤" } else { ">" },
            t.threshold,
            t.dof,
            t.sigma
        ));
    }
    if let Some(t) = &r.fit_test {
        s.push_str(&match t.fit {
            ModelFit::Consistent => format!(
                "model fit: consistent (identification residuals {:.2e}× the noise, ≤ {})\n",
                t.ratio, t.threshold
            ),
            ModelFit::StructuralMismatch => format!(
                "model fit: structural-mismatch (identification residuals {:.3e}× the noise, > {}): \
                 the plant has dynamics the model lacks; the learned schedule lands on the plant, \
                 but its time is the identified model's optimum, not certified as the plant's\n",
                t.ratio, t.threshold
            ),
        });
    }
    if r.held_updates > 0 {
        s.push_str(&format!(
            "run-away stopped: {} update(s) held (they would have made tf more than {}× the first schedule's)\n",
            r.held_updates,
            mintime_core::learn::exact::RUNAWAY
        ));
    }
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    s.push_str(&format!(
        "learned intervals ({}): {}\n\n",
        r.schedule.iter().map(Vec::len).sum::<usize>(),
        r.schedule
            .iter()
            .map(|input| format!("[{}]", list(input)))
            .collect::<Vec<_>>()
            .join(" ; ")
    ));
    if r.model != "acrobot" {
        // The paper's Table 1 is the acrobot's; other models get ours.
        let row = |label: &str, ours: String| format!("{label:<58} {ours:>12}\n");
        s.push_str(&format!("{:<58} {:>12}\n", r.model, "mintime"));
        s.push_str(&row(
            "true minimum time of the plant (s)",
            or_dash(r.true_tf, |t| format!("{t:.6}")),
        ));
        s.push_str(&row(
            "learned minimum time (s)",
            format!("{:.6}", r.learned_tf),
        ));
        s.push_str(&row(
            "error of the learned time (%)",
            or_dash(r.percent_error, |e| format!("{e:.4}")),
        ));
        s.push_str(&row(
            "model-based schedule on the plant, terminal error (1-norm)",
            or_dash(r.model_based_terminal_error_l1, compact),
        ));
        s.push_str(&row(
            "learned schedule on the plant, terminal error (1-norm)",
            format!("{:.3e}", r.terminal_error_l1),
        ));
        return s;
    }
    s.push_str(&format!(
        "{:<58} {:>10} {:>12}\n",
        "Table 1", "paper", "mintime"
    ));
    let row =
        |label: &str, paper: String, ours: String| format!("{label:<58} {paper:>10} {ours:>12}\n");
    s.push_str(&row(
        "true minimum time of the actual plant (s)",
        format!("{:.4}", paper_table::TRUE_TF),
        or_dash(r.true_tf, |t| format!("{t:.6}")),
    ));
    s.push_str(&row(
        "learned minimum time (s)",
        format!("{:.4}", paper_table::LEARNED_TF),
        format!("{:.6}", r.learned_tf),
    ));
    s.push_str(&row(
        "error of the learned time (%)",
        format!("{:.4}", paper_table::PERCENT_ERROR),
        or_dash(r.percent_error, |e| format!("{e:.4}")),
    ));
    s.push_str(&row(
        "model-based schedule on the plant, terminal error (1-norm)",
        format!("~{}", paper_table::MODEL_BASED_TERMINAL_ERROR),
        or_dash(r.model_based_terminal_error_l1, compact),
    ));
    s.push_str(&row(
        "learned schedule on the plant, terminal error (1-norm)",
        "-".into(),
        format!("{:.3e}", r.terminal_error_l1),
    ));
    s
}
