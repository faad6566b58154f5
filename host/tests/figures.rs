//! The figures of `solve --plot`, `plot --schedule` and the learning curves:
//! the legend is off the plot area, each figure has its reference lines,
//! and the learning curves have a dot per trial (thinned for long runs).

use std::path::{Path, PathBuf};

use clap::Parser;
use mintime_core::learn::TrialOutcome;
use mintime_host::commands::plot::{learning_curves, LearningReferences};
use mintime_host::plot::{dot_indices, text_width, Figure, Rect, MAX_DOTS};
use mintime_host::Cli;
use resvg::usvg::roxmltree::{Document, Node};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mintime-figures-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn run(args: &[&str]) -> String {
    let cli = Cli::try_parse_from(std::iter::once("mintime").chain(args.iter().copied()))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut out = Vec::new();
    mintime_host::run(&cli, &mut out).unwrap_or_else(|e| panic!("{args:?}: {e}"));
    String::from_utf8(out).unwrap()
}

fn num(n: &Node, a: &str) -> f64 {
    n.attribute(a)
        .unwrap_or_else(|| panic!("<{}> has no {a}", n.tag_name().name()))
        .parse()
        .unwrap()
}

fn has_class(n: &Node, class: &str) -> bool {
    n.attribute("class")
        .is_some_and(|c| c.split_whitespace().any(|c| c == class))
}

/// The `data-value`s of the reference lines of `class`.
fn refs(doc: &Document, class: &str) -> Vec<f64> {
    doc.descendants()
        .filter(|n| n.tag_name().name() == "line" && has_class(n, "ref") && has_class(n, class))
        .map(|n| num(&n, "data-value"))
        .collect()
}

/// The legend's text, its wrapped lines joined by spaces.
fn legend_text(doc: &Document) -> String {
    doc.descendants()
        .filter(|n| n.tag_name().name() == "tspan")
        .filter_map(|n| n.text())
        .collect::<Vec<_>>()
        .join(" ")
}

fn rect_of(n: &Node) -> Rect {
    Rect {
        x: num(n, "x"),
        y: num(n, "y"),
        w: num(n, "width"),
        h: num(n, "height"),
    }
}

/// Checks the emitted legend box against the emitted plot area, and every
/// reference line lies in the plot area; returns the document's text.
fn check_svg(path: &Path) -> String {
    let svg = std::fs::read_to_string(path).unwrap();
    let doc = Document::parse(&svg).unwrap();
    let plot = doc
        .descendants()
        .find(|n| n.attribute("id") == Some("plot-area"))
        .map(|n| rect_of(&n))
        .unwrap();
    let legend = doc
        .descendants()
        .find(|n| has_class(n, "legend-box"))
        .map(|n| rect_of(&n))
        .unwrap();
    let root = doc.root_element();
    let canvas = Rect {
        x: 0.0,
        y: 0.0,
        w: num(&root, "width"),
        h: num(&root, "height"),
    };
    assert!(
        !legend.intersects(&plot),
        "{}: {legend:?} over {plot:?}",
        path.display()
    );
    assert!(canvas.contains(&legend), "{}", path.display());
    for line in doc.descendants().filter(|n| has_class(n, "ref")) {
        let (x1, x2) = (num(&line, "x1"), num(&line, "x2"));
        let (y1, y2) = (num(&line, "y1"), num(&line, "y2"));
        for (x, y) in [(x1, y1), (x2, y2)] {
            assert!(
                x >= plot.x && x <= plot.right() && y >= plot.y && y <= plot.bottom(),
                "{}: reference line outside the plot area",
                path.display()
            );
        }
    }
    svg
}

#[test]
fn solve_plot_marks_target_bounds_and_final_time() {
    let dir = temp("solve");
    run(&["solve", "--plot", dir.to_str().unwrap()]);
    let mut tf = Vec::new();
    for stem in [
        "fig2_switching_function",
        "fig3_joint_angles",
        "fig4_torque",
    ] {
        let svg = check_svg(&dir.join(format!("{stem}.svg")));
        let doc = Document::parse(&svg).unwrap();
        let v = refs(&doc, "ref-final-time");
        assert_eq!(v.len(), 1, "{stem}: one tf line");
        assert!(svg.contains("tf* = 5.5658 s"), "{stem}: tf* in the legend");
        tf.push(v[0]);
        match stem {
            "fig3_joint_angles" => {
                let t = refs(&doc, "ref-target");
                assert_eq!(t.len(), 1);
                assert!((t[0] - std::f64::consts::PI).abs() < 1e-12);
                assert!(svg.contains("θ1 = π"));
            }
            "fig4_torque" => {
                let mut b = refs(&doc, "ref-bound");
                b.sort_by(f64::total_cmp);
                assert_eq!(b, vec![-3.0, 3.0]);
                assert!(svg.contains("±u_max = ±3 N·m"));
            }
            _ => assert!(refs(&doc, "ref-target").is_empty() && refs(&doc, "ref-bound").is_empty()),
        }
    }
    assert!(
        tf.iter().all(|t| (t - 5.5658).abs() < 1e-4 && *t == tf[0]),
        "{tf:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plot_schedule_of_other_models_marks_their_bounds() {
    let dir = temp("planar");
    let d = dir.to_str().unwrap();
    run(&[
        "plot",
        "--model",
        "planar-double-integrator",
        "--param",
        "b2=2",
        "--schedule=-1,1;-0.5,1.5",
        "--out",
        d,
    ]);
    let svg = check_svg(&dir.join("inputs.svg"));
    let doc = Document::parse(&svg).unwrap();
    let mut b = refs(&doc, "ref-bound");
    b.sort_by(f64::total_cmp);
    assert_eq!(b, vec![-2.0, -1.0, 1.0, 2.0]);
    assert!(svg.contains("bounds of u1: ±1") && svg.contains("bounds of u2: ±2"));
    assert_eq!(refs(&doc, "ref-final-time"), vec![2.0]);
    let svg = check_svg(&dir.join("states.svg"));
    let doc = Document::parse(&svg).unwrap();
    // Not verified as optimal: tf, not tf*; no θ₁ target on other models.
    assert!(svg.contains("tf = 2 s") && refs(&doc, "ref-target").is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

fn history(n: usize) -> Vec<TrialOutcome> {
    (0..n)
        .map(|i| {
            let e = 10f64.powf(-(i as f64) * 10.0 / n as f64);
            TrialOutcome {
                trial: i,
                tf: 7.8 - 0.25 * (1.0 - (-(i as f64) / 5.0).exp()),
                intervals: 13,
                terminal_error: e,
                terminal_error_l1: 2.0 * e,
                step: e,
                updated: true,
                converged: false,
                optimality: mintime_core::learn::Optimality::Unknown,
                noise_test: None,
                fit_test: None,
                held: false,
            }
        })
        .collect()
}

fn dots(doc: &Document, series: usize) -> usize {
    let id = format!("dots-{series}");
    doc.descendants()
        .filter(|n| has_class(n, "dot"))
        .filter(|n| n.parent().and_then(|p| p.attribute("id")) == Some(id.as_str()))
        .count()
}

#[test]
fn learning_curves_have_a_dot_per_trial_and_their_references() {
    let known = LearningReferences {
        true_tf: Some(7.5512),
        terminal_tol: Some(1e-9),
    };
    for n in [1, 40, MAX_DOTS, 3000] {
        let [tf, err] = learning_curves(&history(n), &known);
        let expected = dot_indices(n).0.len();
        assert!(expected <= MAX_DOTS + 1);
        let doc_tf = tf.to_svg();
        let doc = Document::parse(&doc_tf).unwrap();
        assert_eq!(dots(&doc, 0), expected, "tf, {n} trials");
        assert_eq!(refs(&doc, "ref-optimum"), vec![7.5512]);
        let svg = err.to_svg();
        let doc = Document::parse(&svg).unwrap();
        assert_eq!((dots(&doc, 0), dots(&doc, 1)), (expected, expected), "{n}");
        if n == 1 {
            // One trial spans no decades: 1e-9 is too far below to show.
            assert!(refs(&doc, "ref-tolerance").is_empty());
            assert!(legend_text(&doc).contains("= 1e-9 (off scale)"));
        } else {
            assert_eq!(refs(&doc, "ref-tolerance"), vec![1e-9]);
        }
        if n <= MAX_DOTS {
            assert_eq!(expected, n);
        }
    }
    // Without references (learning_figures), none are drawn.
    let [tf, err] = learning_curves(&history(10), &LearningReferences::default());
    for fig in [tf, err] {
        let svg = fig.to_svg();
        assert!(!svg.contains(r#"class="ref "#), "{}", fig.title);
    }
}

#[test]
fn plot_state_writes_learning_curves_with_tf_star_and_tolerance() {
    let dir = temp("state");
    let state = dir.join("state.json");
    std::fs::create_dir_all(&dir).unwrap();
    let s = state.to_str().unwrap();
    run(&[
        "learn",
        "--learner",
        "exact",
        "--trials",
        "3",
        "--state",
        s,
        "--json",
    ]);
    let out = dir.join("plots");
    run(&["plot", "--state", s, "--out", out.to_str().unwrap()]);
    let svg = check_svg(&out.join("learning_tf.svg"));
    let doc = Document::parse(&svg).unwrap();
    let t = refs(&doc, "ref-optimum");
    assert!(t.len() == 1 && (t[0] - 7.5512).abs() < 1e-4, "{t:?}");
    assert_eq!(dots(&doc, 0), 3);
    let svg = check_svg(&out.join("learning_terminal_error.svg"));
    let doc = Document::parse(&svg).unwrap();
    assert_eq!(refs(&doc, "ref-tolerance"), vec![1e-9]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The legend's text as rendered with the system's fonts stays inside the
/// legend box (the layout's width estimate is not too small) and off the
/// plot area.
#[test]
fn rendered_legend_text_fits_its_box() {
    let mut options = resvg::usvg::Options::default();
    options.fontdb_mut().load_system_fonts();
    if options.fontdb.is_empty() {
        eprintln!("no system fonts: skipped");
        return;
    }
    let [tf, err] = learning_curves(
        &history(3000),
        &LearningReferences {
            true_tf: Some(7.5),
            terminal_tol: Some(1e-9),
        },
    );
    let wide = Figure {
        title: "wide".into(),
        series: vec![mintime_host::plot::Series {
            label: "WWWWWWWWWWWWWWWWWWWW mmmmmmmmmmmmmmmm MMMMMMMMMM %%%%%%%% θθθθ ‖‖ −−".into(),
            points: vec![(0.0, 0.0), (1.0, 1.0)],
            ..Default::default()
        }],
        ..Figure::default()
    };
    for fig in [tf, err, wide] {
        let svg = fig.to_svg();
        let tree = resvg::usvg::Tree::from_str(&svg, &options).unwrap();
        let lay = fig.layout();
        for i in 0..lay.entries.len() {
            let node = tree
                .node_by_id(&format!("legend-text-{i}"))
                .unwrap_or_else(|| panic!("legend-text-{i}"));
            let b = node.abs_bounding_box();
            let text = Rect {
                x: f64::from(b.x()),
                y: f64::from(b.y()),
                w: f64::from(b.width()),
                h: f64::from(b.height()),
            };
            assert!(
                lay.legend.contains(&text) && !text.intersects(&lay.plot),
                "{}: entry {i} {text:?} outside {:?}",
                fig.title,
                lay.legend
            );
        }
    }
    assert!(text_width("W", 14.0) >= 13.8);
}
