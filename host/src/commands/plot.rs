//! `mintime plot` and the `--plot DIR` of `solve` and `learn`: the paper's
//! Fig. 2 (switching function `∂H/∂u = λᵀg` with the switching instants
//! marked), Fig. 3 (joint angles), Fig. 4 (torque), and the learning curves,
//! each as SVG and PNG (see [`crate::plot`]).
//!
//! Reference lines: the final time tf as a vertical line on the three
//! time-axis figures (`tf*` when the Pontryagin check passed); θ₁ = π (the
//! target, upright) on the acrobot's joint angles; the input bounds `±u_max`
//! on the input figure; and on the learning curves the plant's true minimum
//! time and the convergence tolerance, when known ([`LearningReferences`]).

use std::io::Write;
use std::path::Path;

use mintime_core::integrate::Integrator;
use mintime_core::learn::TrialOutcome;
use mintime_core::pmp::{check, PmpSettings};
use mintime_core::solver::{Problem, Settings, Status};
use mintime_core::trajectory::{input_vector, simulate_sampled, Plan};
use mintime_core::ControlAffine;

use super::apply_integrator;
use crate::cli::PlotArgs;
use crate::error::CliError;
use crate::learning::{load_state, Experiment};
use crate::models::{self, Instance, Sched, CAPACITY};
use crate::plot::{short, Figure, RefKind, Reference, Series};

const COLORS: [&str; 4] = ["#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd"];

/// Writes Fig. 2–4 for `schedule` on `inst`; returns the files' stems.
pub fn schedule_figures<M, const N: usize, const R: usize>(
    inst: &Instance<M, N>,
    schedule: &Sched,
    settings: &Settings,
    dir: &Path,
    acrobot: bool,
) -> Result<Vec<String>, CliError>
where
    M: ControlAffine<f64, N, R>,
{
    let problem = Problem {
        model: &inst.model,
        x0: inst.x0,
        xf: inst.xf,
    };
    let mut switching: Vec<Vec<(f64, f64)>> = vec![Vec::new(); R];
    let pmp = PmpSettings {
        samples: 2000,
        ..PmpSettings::default()
    };
    let report = check::<M, N, R, CAPACITY>(&problem, schedule, settings, &pmp, &mut |s| {
        for (j, curve) in switching.iter_mut().enumerate() {
            curve.push((s.t, s.switching[j]));
        }
    })
    .map_err(CliError::core("costate for the plots"))?;
    let mut switches = Vec::new();
    for j in 0..R {
        let mut t = 0.0;
        let arcs = schedule.arcs_of(j);
        for arc in &arcs[..arcs.len().saturating_sub(1)] {
            t += arc.duration;
            switches.push(t);
        }
    }
    let tf = schedule.tf();
    let final_time = Reference::vertical(
        RefKind::FinalTime,
        tf,
        if report.verified {
            format!("tf* = {} s (final time, optimal)", short(tf))
        } else {
            format!("tf = {} s (final time)", short(tf))
        },
    );
    let mut names = Vec::new();
    let fig2 = Figure {
        title: format!(
            "Fig. 2: switching function ∂H/∂u = λᵀg(x) (Pontryagin check {})",
            if report.verified { "passed" } else { "FAILED" }
        ),
        x_label: "time t (s)".into(),
        y_label: "∂H/∂u = λᵀg (s per N·m)".into(),
        series: switching
            .into_iter()
            .enumerate()
            .map(|(j, points)| Series {
                label: if R == 1 {
                    "λᵀg".into()
                } else {
                    format!("λᵀg{}", j + 1)
                },
                points,
                color: COLORS[j % 4],
                step: false,
                dots: false,
            })
            .collect(),
        markers: switches.clone(),
        marker_label: Some("switching instants".into()),
        references: vec![final_time.clone()],
        log_y: false,
        integer_x: false,
    };
    fig2.write(dir, "fig2_switching_function")?;
    names.push("fig2_switching_function".into());

    let mut integrator = Integrator::new(settings.tolerances, settings.sensitivity)
        .map_err(CliError::usage("integrator settings"))?;
    let mut states: Vec<Vec<(f64, f64)>> = vec![Vec::new(); N];
    simulate_sampled::<M, N, R, CAPACITY>(
        &inst.model,
        &inst.x0,
        schedule,
        &mut integrator,
        Some(schedule.tf() / 1000.0),
        &mut |t, x| {
            for (i, s) in states.iter_mut().enumerate() {
                s.push((t, x[i]));
            }
            Ok(())
        },
    )
    .map_err(CliError::core("simulating for the plots"))?;
    let (title, y_label, shown, names_of): (&str, &str, usize, Vec<String>) = if acrobot {
        (
            "Fig. 3: joint angles",
            "angle (rad)",
            2,
            vec!["θ1 (from straight down)".into(), "θ2 (relative)".into()],
        )
    } else {
        (
            "states",
            "state",
            N,
            (1..=N).map(|i| format!("x{i}")).collect(),
        )
    };
    let fig3 = Figure {
        title: title.into(),
        x_label: "time t (s)".into(),
        y_label: y_label.into(),
        series: states
            .into_iter()
            .take(shown)
            .enumerate()
            .map(|(i, points)| Series {
                label: names_of[i].clone(),
                points,
                color: COLORS[i % 4],
                step: false,
                dots: false,
            })
            .collect(),
        markers: switches.clone(),
        marker_label: Some("switching instants".into()),
        references: if acrobot {
            vec![
                Reference::horizontal(
                    RefKind::Target,
                    vec![inst.xf[0]],
                    "θ1 = π (target: upright)",
                ),
                final_time.clone(),
            ]
        } else {
            vec![final_time.clone()]
        },
        log_y: false,
        integer_x: false,
    };
    let stem = if acrobot {
        "fig3_joint_angles"
    } else {
        "states"
    };
    fig3.write(dir, stem)?;
    names.push(stem.into());

    let plan =
        Plan::<R, CAPACITY>::new(&schedule.normalized()).map_err(CliError::core("schedule"))?;
    let bounds = inst.model.input_bounds();
    let mut inputs: Vec<Vec<(f64, f64)>> = vec![Vec::new(); R];
    for seg in &plan.segments {
        let u = input_vector(&bounds, &seg.levels);
        for j in 0..R {
            inputs[j].push((seg.start, u[j]));
            inputs[j].push((seg.start + seg.duration, u[j]));
        }
    }
    let fig4 = Figure {
        title: if acrobot {
            "Fig. 4: torque at the second joint".into()
        } else {
            "inputs".into()
        },
        x_label: "time t (s)".into(),
        y_label: if acrobot {
            "torque u (N·m)".into()
        } else {
            "input u".into()
        },
        series: inputs
            .into_iter()
            .enumerate()
            .map(|(j, points)| Series {
                label: if R == 1 {
                    "u".into()
                } else {
                    format!("u{}", j + 1)
                },
                points,
                color: COLORS[j % 4],
                step: true,
                dots: false,
            })
            .collect(),
        markers: Vec::new(),
        marker_label: None,
        references: {
            let mut refs = bound_references(&inst.bounds, if acrobot { " N·m" } else { "" });
            refs.push(final_time);
            refs
        },
        log_y: false,
        integer_x: false,
    };
    let stem = if acrobot { "fig4_torque" } else { "inputs" };
    fig4.write(dir, stem)?;
    names.push(stem.into());
    Ok(names)
}

/// The input bounds as reference lines, one legend entry per distinct
/// `(u_min, u_max)`: `±u_max` for a single input, else naming the inputs.
fn bound_references(bounds: &[(f64, f64)], unit: &str) -> Vec<Reference> {
    let mut groups: Vec<((f64, f64), Vec<usize>)> = Vec::new();
    for (j, &b) in bounds.iter().enumerate() {
        match groups.iter_mut().find(|(g, _)| *g == b) {
            Some((_, inputs)) => inputs.push(j),
            None => groups.push((b, vec![j])),
        }
    }
    groups
        .into_iter()
        .map(|((lo, hi), inputs)| {
            let range = if lo == -hi {
                format!("±{}{unit}", short(hi))
            } else {
                format!("[{}, {}]{unit}", short(lo), short(hi))
            };
            let label = if bounds.len() == 1 {
                if lo == -hi {
                    format!("±u_max = {range} (input bounds)")
                } else {
                    format!("input bounds {range}")
                }
            } else {
                let names: Vec<String> = inputs.iter().map(|j| format!("u{}", j + 1)).collect();
                format!("bounds of {}: {range}", names.join(", "))
            };
            Reference::horizontal(RefKind::Bound, vec![lo, hi], label)
        })
        .collect()
}

/// What the learning curves mark besides the data, when known.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LearningReferences {
    /// The plant's true minimum time `tf*`: a horizontal line on
    /// `learning_tf` (`LearnReport::true_tf`).
    pub true_tf: Option<f64>,
    /// The convergence test's terminal tolerance on `‖x_m(tf) − xf‖∞`: a
    /// horizontal line on `learning_terminal_error` (`Experiment::terminal_tol`).
    pub terminal_tol: Option<f64>,
}

impl LearningReferences {
    /// Both lines for `experiment`, with the true optimum solved on its
    /// plant's parameters from its initial schedule (as `learn` does for
    /// Table 1); `true_tf` is `None` if that solve does not converge.
    pub fn of(experiment: &Experiment) -> Self {
        Self {
            true_tf: true_optimum_tf(experiment),
            terminal_tol: Some(experiment.terminal_tol),
        }
    }
}

/// The plant's minimum time, solved on its parameters from the experiment's
/// initial schedule.
fn true_optimum_tf(experiment: &Experiment) -> Option<f64> {
    let model = experiment.plant_model().ok()?;
    let initial = experiment.initial_schedule().ok()?;
    let values = &experiment.plant_params;
    let (x0, xf) = model.task(values).ok()?;
    let solved = model
        .solve_verified(values, &x0, &xf, &initial, &Settings::default())
        .ok()?;
    (solved.status == Status::Converged).then(|| solved.schedule.tf())
}

/// Writes the learning curves (tf and terminal error per trial), without
/// reference lines; see [`learning_figures_with`].
pub fn learning_figures(history: &[TrialOutcome], dir: &Path) -> Result<Vec<String>, CliError> {
    learning_figures_with(history, dir, &LearningReferences::default())
}

/// The two learning curves, a dot per trial (thinned beyond
/// [`crate::plot::MAX_DOTS`] trials), with the lines of `refs`.
pub fn learning_curves(history: &[TrialOutcome], refs: &LearningReferences) -> [Figure; 2] {
    let tf = Figure {
        title: "learning curve: final time per trial".into(),
        x_label: "trial".into(),
        y_label: "tf (s)".into(),
        series: vec![Series {
            label: "tf of the schedule run".into(),
            points: history.iter().map(|o| (o.trial as f64, o.tf)).collect(),
            color: COLORS[0],
            step: false,
            dots: true,
        }],
        references: refs
            .true_tf
            .filter(|t| t.is_finite())
            .map(|t| {
                Reference::horizontal(
                    RefKind::Optimum,
                    vec![t],
                    format!("true optimum tf* = {} s", short(t)),
                )
            })
            .into_iter()
            .collect(),
        integer_x: true,
        ..Figure::default()
    };
    let err = Figure {
        title: "learning curve: terminal error on the plant per trial".into(),
        x_label: "trial".into(),
        y_label: "terminal error ‖x_m(tf) − xf‖ (rad, rad/s)".into(),
        series: vec![
            Series {
                label: "‖x_m(tf) − xf‖₁ (1-norm, Table 1)".into(),
                points: history
                    .iter()
                    .map(|o| (o.trial as f64, o.terminal_error_l1))
                    .collect(),
                color: COLORS[2],
                step: false,
                dots: true,
            },
            Series {
                label: "‖x_m(tf) − xf‖∞ (max-norm, the convergence test)".into(),
                points: history
                    .iter()
                    .map(|o| (o.trial as f64, o.terminal_error))
                    .collect(),
                color: COLORS[0],
                step: false,
                dots: true,
            },
        ],
        references: refs
            .terminal_tol
            .filter(|t| t.is_finite() && *t > 0.0)
            .map(|t| {
                Reference::horizontal(
                    RefKind::Tolerance,
                    vec![t],
                    format!("convergence tolerance on ‖·‖∞ = {}", short(t)),
                )
            })
            .into_iter()
            .collect(),
        log_y: true,
        integer_x: true,
        ..Figure::default()
    };
    [tf, err]
}

/// Writes the learning curves of [`learning_curves`]; returns the stems.
pub fn learning_figures_with(
    history: &[TrialOutcome],
    dir: &Path,
    refs: &LearningReferences,
) -> Result<Vec<String>, CliError> {
    let [tf, err] = learning_curves(history, refs);
    tf.write(dir, "learning_tf")?;
    err.write(dir, "learning_terminal_error")?;
    Ok(vec!["learning_tf".into(), "learning_terminal_error".into()])
}

/// Checks a figure directory (`flag DIR`) before any work: the directory
/// is created and must take a file, so that figures are not lost at the
/// end of a run, and a directory that cannot be written is a usage error
/// (exit 2) for every command that writes figures.
pub fn check_plot_dir(flag: &str, dir: &std::path::Path) -> Result<(), CliError> {
    let refuse = |e: std::io::Error| {
        CliError::Usage(format!(
            "{flag} {}: cannot write figures there: {e}",
            dir.display()
        ))
    };
    std::fs::create_dir_all(dir).map_err(refuse)?;
    let probe = dir.join(".mintime-write-test");
    std::fs::write(&probe, b"").map_err(refuse)?;
    std::fs::remove_file(&probe).map_err(refuse)
}

/// Runs the subcommand.
pub fn run(args: &PlotArgs, out: &mut dyn Write) -> Result<(), CliError> {
    if args.state.is_none() && args.schedule.is_none() {
        return Err(CliError::Usage(
            "give --schedule LIST or --state FILE".into(),
        ));
    }
    check_plot_dir("--out", &args.out)?;
    let mut settings = Settings::default();
    apply_integrator(&mut settings, &args.integrator);
    let mut written = Vec::new();
    if let Some(path) = &args.state {
        let state = load_state(path)?
            .ok_or_else(|| CliError::Usage(format!("no state file at {}", path.display())))?;
        state.consistent(path, state.experiment.registered()?)?;
        written.extend(learning_figures_with(
            &state.history,
            &args.out,
            &LearningReferences::of(&state.experiment),
        )?);
        // The learned schedule on the plant the state learned on, whatever
        // its model.
        let model = state.experiment.plant_model()?;
        let plant = models::Loaded {
            model,
            values: models::with_changes(
                model,
                &state.experiment.plant_params,
                &[],
                "the state's plant",
            )?,
        };
        written.extend(models::visit(
            &plant,
            ScheduleFigures {
                schedule: &state.learner.schedule.normalized(),
                settings: &settings,
                dir: &args.out,
                acrobot: plant.name() == "acrobot",
            },
        )??);
    } else if let Some(lists) = &args.schedule {
        let loaded = args.model.load()?;
        let schedule = models::schedule_to_run(&loaded, lists, "schedule")?;
        written.extend(models::visit(
            &loaded,
            ScheduleFigures {
                schedule: &schedule,
                settings: &settings,
                dir: &args.out,
                acrobot: loaded.name() == "acrobot",
            },
        )??);
    }
    if args.output.json {
        let files: Vec<String> = written
            .iter()
            .flat_map(|n| {
                ["svg", "png"].map(|ext| args.out.join(format!("{n}.{ext}")).display().to_string())
            })
            .collect();
        writeln!(out, "{}", serde_json::json!({ "files": files }))?;
        return Ok(());
    }
    for name in written {
        writeln!(
            out,
            "wrote {0}/{name}.svg and {0}/{name}.png",
            args.out.display()
        )?;
    }
    Ok(())
}

/// [`schedule_figures`] as an [`models::InstanceVisitor`].
pub struct ScheduleFigures<'a> {
    /// The schedule drawn.
    pub schedule: &'a Sched,
    /// Integrator settings.
    pub settings: &'a Settings,
    /// Where the files go.
    pub dir: &'a Path,
    /// Whether the acrobot's references are drawn.
    pub acrobot: bool,
}

impl models::InstanceVisitor for ScheduleFigures<'_> {
    type Out = Result<Vec<String>, CliError>;
    fn visit<M, const N: usize, const R: usize>(self, inst: &Instance<M, N>) -> Self::Out
    where
        M: ControlAffine<f64, N, R> + Clone + 'static,
    {
        schedule_figures::<M, N, R>(inst, self.schedule, self.settings, self.dir, self.acrobot)
    }
}
