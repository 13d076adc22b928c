//! Tests of the pictures.

use super::*;
use crate::world::{run, Run};

fn scenario(name: &str) -> Scenario {
    Scenario::builtin(name).expect("built-in scenario")
}

fn rollout(sc: &Scenario, weights: &[f64]) -> Rollout {
    let mut r = Run::new(sc, weights, sc.robot.start.nominal());
    r.record = true;
    run(&r).expect("runs")
}

/// Rollouts with the true and the paper's weights.
fn pair(sc: &Scenario) -> (Rollout, Rollout) {
    let paper = sc.paper_weights.clone().expect("paper surrogate");
    (rollout(sc, &sc.true_weights), rollout(sc, &paper))
}

fn panels<'a>(t: &'a Rollout, p: &'a Rollout) -> Vec<Panel<'a>> {
    vec![
        Panel {
            title: "true cost".into(),
            rollout: t,
        },
        Panel {
            title: "paper surrogate".into(),
            rollout: p,
        },
    ]
}

#[test]
#[ignore = "writes sample pictures to the temporary directory"]
fn samples() {
    let dir = std::env::temp_dir().join("ocd-mpc-plots");
    std::fs::create_dir_all(&dir).expect("dir");
    for name in ["finite-horizon", "local-opt", "replanning"] {
        let sc = scenario(name);
        let (t, p) = pair(&sc);
        for ext in ["png", "svg"] {
            let path = dir.join(format!("{name}.{ext}"));
            draw(&sc, &panels(&t, &p), &path).expect("draws");
            eprintln!("wrote {}", path.display());
        }
        let small = dir.join(format!("{name}-small.png"));
        draw_sized(&sc, &panels(&t, &p), &small, (1000, 480)).expect("draws");
    }
}

/// A file in the temporary directory, unique to the test process, removed on drop.
struct Temp(std::path::PathBuf);

impl Drop for Temp {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

impl AsRef<Path> for Temp {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl std::ops::Deref for Temp {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

fn temp(name: &str) -> Temp {
    let pid = std::process::id();
    Temp(std::env::temp_dir().join(format!("ocd-mpc-plot-test-{pid}-{name}")))
}

fn count(text: &str, needle: &str) -> usize {
    text.matches(needle).count()
}

/// The hex colour as the SVG backend writes it.
fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// The PNG signature and the width and height in its IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.len() > 24, "a PNG file is longer");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

#[test]
fn svg_has_one_robot_marker_per_step_and_the_titles() {
    let sc = scenario("finite-horizon");
    let (t, p) = pair(&sc);
    let svg = svg_string(&sc, &panels(&t, &p), None).expect("draws");
    let svg = svg.trim();
    assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
    assert_eq!(count(svg, "<svg"), 1);
    // Every element is closed: self-closing tags, or text with its end tag.
    assert_eq!(count(svg, "<text"), count(svg, "</text>"));
    assert_eq!(count(svg, "<"), count(svg, ">"));
    let (w, h) = natural_size(&sc, &panels(&t, &p)).expect("size");
    assert!(svg.contains(&format!("width=\"{w}\" height=\"{h}\"")));

    let steps = t.outcomes[0].steps.len() + p.outcomes[0].steps.len();
    assert_eq!(steps, 2 * sc.steps);
    let robot = format!("stroke=\"{}\"", hex(ROBOT_OUTLINE));
    assert_eq!(
        count(svg, &robot),
        steps,
        "one outlined robot marker per step"
    );
    // No hypotheses in scenario 1: no hollow grey markers.
    assert_eq!(count(svg, &format!("stroke=\"{}\"", hex(HYPOTHESIS))), 0);

    assert!(svg.contains("Scenario `finite-horizon`"));
    for (panel, r) in [("true cost", &t), ("paper surrogate", &p)] {
        let title = format!(
            "{panel}  \u{2014}  true cost of the rollout {}",
            num(r.true_cost)
        );
        assert!(svg.contains(&title), "title `{title}`");
    }
    assert_eq!(
        count(svg, "cost of these weights"),
        2,
        "a heatmap per panel"
    );
    assert!(svg.contains("px (across)") && svg.contains("py (forward)"));
    assert!(
        svg.contains("logarithmic"),
        "the caption explains the scale"
    );
}

#[test]
fn replanning_has_a_picture_per_outcome_and_hollow_hypotheses() {
    let sc = scenario("replanning");
    let t = rollout(&sc, &sc.true_weights);
    let panel = [Panel {
        title: "true cost".into(),
        rollout: &t,
    }];
    let svg = svg_string(&sc, &panel, None).expect("draws");
    assert_eq!(t.outcomes.len(), 2);
    assert!(svg.contains("outcome A (p = 0.5)") && svg.contains("outcome B (p = 0.5)"));
    let robot = format!("stroke=\"{}\"", hex(ROBOT_OUTLINE));
    assert_eq!(count(&svg, &robot), 2 * sc.steps);
    // Before the reveal at t = 3 both hypotheses are drawn hollow in both outcomes:
    // 2 outcomes x 2 hypotheses x 3 steps, plus the legend's.
    let reveal = sc.cars[0].reveal.expect("a reveal");
    assert_eq!(reveal, 3);
    let hollow = format!("stroke=\"{}\"", hex(HYPOTHESIS));
    let circles = svg
        .lines()
        .filter(|l| l.starts_with("<circle") && l.contains(&hollow))
        .count();
    assert_eq!(circles, 2 * 2 * reveal + 1);
    assert!(
        svg.contains("(not real)"),
        "the unrealised hypothesis is named"
    );
    assert!(svg.contains("reveal at t = 3"));
}

#[test]
fn png_has_the_signature_and_the_requested_size() {
    let sc = scenario("finite-horizon");
    let (t, p) = pair(&sc);
    let path = temp("sized.png");
    // Without a system font this fails with a message saying what to install.
    draw_sized(&sc, &panels(&t, &p), &path, (900, 500)).unwrap_or_else(|e| panic!("{e}"));
    let bytes = std::fs::read(&path).expect("written");
    assert_eq!(png_size(&bytes), (900, 500));

    let natural = temp("natural.png");
    draw(&sc, &panels(&t, &p), &natural).expect("draws");
    let size = natural_size(&sc, &panels(&t, &p)).expect("size");
    assert_eq!(png_size(&std::fs::read(&natural).expect("written")), size);
}

#[test]
fn same_input_same_bytes() {
    let sc = scenario("replanning");
    let (t, p) = pair(&sc);
    let a = svg_string(&sc, &panels(&t, &p), None).expect("draws");
    let b = svg_string(&sc, &panels(&t, &p), None).expect("draws");
    assert!(a == b, "the SVG text is identical");
    let (pa, pb) = (temp("same-a.png"), temp("same-b.png"));
    draw(&sc, &panels(&t, &p), &pa).expect("draws");
    draw(&sc, &panels(&t, &p), &pb).expect("draws");
    let (ba, bb) = (std::fs::read(&pa), std::fs::read(&pb));
    assert!(
        ba.is_ok() && ba.ok() == bb.ok(),
        "the PNG bytes are identical"
    );
    let (sa, sb) = (temp("same-a.svg"), temp("same-b.svg"));
    draw(&sc, &panels(&t, &p), &sa).expect("draws");
    draw(&sc, &panels(&t, &p), &sb).expect("draws");
    assert_eq!(std::fs::read_to_string(&sa).ok(), Some(a));
    assert_eq!(std::fs::read(&sa).ok(), std::fs::read(&sb).ok());
}

#[test]
fn unknown_extensions_and_bad_input_are_errors() {
    let sc = scenario("finite-horizon");
    let t = rollout(&sc, &sc.true_weights);
    let one = [Panel {
        title: "true cost".into(),
        rollout: &t,
    }];
    let jpg = temp("picture.JPG");
    assert_eq!(
        draw(&sc, &one, &jpg),
        Err(PlotError::UnknownFormat("jpg".into()))
    );
    assert!(!jpg.exists(), "nothing written");
    let none = temp("picture");
    let e = draw(&sc, &one, &none).expect_err("no extension");
    assert_eq!(e, PlotError::UnknownFormat(String::new()));
    assert!(e.to_string().contains(".svg or .png"), "{e}");
    assert!(PlotError::UnknownFormat("gif".into())
        .to_string()
        .contains("`.gif`"));

    assert_eq!(draw(&sc, &[], &temp("empty.svg")), Err(PlotError::NoPanels));
    assert_eq!(
        draw_sized(&sc, &one, &temp("zero.svg"), (0, 10)),
        Err(PlotError::ZeroSize)
    );

    // Not recorded: no steps to draw.
    let w = sc.true_weights.clone();
    let bare = run(&Run::new(&sc, &w, sc.robot.start.nominal())).expect("runs");
    let e = svg_string(
        &sc,
        &[Panel {
            title: "bare".into(),
            rollout: &bare,
        }],
        None,
    )
    .expect_err("not recorded");
    assert!(
        matches!(&e, PlotError::BadPanel { title, problem } if title == "bare" && problem.contains("record")),
        "{e}"
    );
    // A rollout of another scenario.
    let other = scenario("local-opt");
    let e = svg_string(&other, &one, None).expect_err("other scenario");
    assert!(e.to_string().contains("not `local-opt`"), "{e}");
}

#[test]
fn the_heatmap_is_the_cost_of_the_rollouts_weights() {
    let sc = scenario("finite-horizon");
    let t = rollout(&sc, &sc.true_weights);
    let panel = Panel {
        title: "true cost".into(),
        rollout: &t,
    };
    let fig = Figure::new(&sc, std::slice::from_ref(&panel)).expect("figure");
    let heat = &fig.panels[0].heat;
    assert_eq!(heat.values.len(), heat.nx * heat.ny);
    assert_eq!(heat.v, sc.robot.start.nominal()[2]);
    // The human at t = 0 is the only other car; the collision bump around it is the
    // most expensive place on the map.
    let human = [sc.cars[0].start[0] as f32, sc.cars[0].start[1] as f32];
    assert_eq!(heat.others, vec![human]);
    let (imax, _) = heat
        .values
        .iter()
        .enumerate()
        .fold(
            (0, f64::NEG_INFINITY),
            |b, (i, v)| if *v > b.1 { (i, *v) } else { b },
        );
    let (i, j) = (imax % heat.nx, imax / heat.nx);
    let x = fig.xr.0 + (i as f64 + 0.5) / heat.nx as f64 * (fig.xr.1 - fig.xr.0);
    let y = fig.yr.1 - (j as f64 + 0.5) / heat.ny as f64 * (fig.yr.1 - fig.yr.0);
    assert!((x - f64::from(human[0])).abs() < 0.02, "x {x}");
    assert!((y - f64::from(human[1])).abs() < 0.03, "y {y}");
    // The value at a cell is w . phi with the rollout's weights.
    let model = sc.car_model();
    let state = State::new(x as f32, y as f32, heat.v, core::f32::consts::FRAC_PI_2);
    let others = [AgentPosition {
        px: human[0],
        py: human[1],
        p: 1.0,
    }];
    let phi = feature_values::<Libm, 3>(&model, &state, &others, mpc_core::Combine::Max);
    let w = Weights::<3>::from_slice(&t.weights).expect("weights");
    let w = w.normalized().expect("normalized");
    assert_eq!(heat.values[imax], f64::from(w.dot(&phi)));
    assert_eq!(heat.scale.max, heat.values[imax]);
}

#[test]
fn the_colour_scale_inverts_and_orders() {
    let s = Scale::new(&[-0.5, 0.0, 0.25, 2.0]);
    assert_eq!((s.min, s.max), (-0.5, 2.0));
    assert_eq!(s.frac(-0.5), 0.0);
    assert!((s.frac(2.0) - 1.0).abs() < 1e-12);
    for f in [0.0, 0.1, 0.5, 0.9, 1.0] {
        assert!((s.frac(s.value(f)) - f).abs() < 1e-9, "{f}");
    }
    assert!(s.frac(0.0) < s.frac(0.25) && s.level(2.0) == LEVELS - 1 && s.level(-0.5) == 0);
    let flat = Scale::new(&[1.0, 1.0]);
    assert_eq!(flat.frac(1.0), 0.5);
    assert_eq!(num(0.0703), "0.0703");
    assert_eq!(num(-0.0), "0");
    assert_eq!(num(12.345), "12.3");
    assert_eq!(tick(-0.0001, 1), "0");
    assert_eq!(tick(-0.2, 1), "-0.2");
}

#[test]
fn a_missing_font_is_a_clear_error() {
    let missing = vec![
        "/nonexistent/font.ttf".to_owned(),
        // Readable, but not a font.
        concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml").to_owned(),
    ];
    assert_eq!(register_first_font(&missing), Err(missing.clone()));
    let e = PlotError::NoFont { tried: missing };
    let text = e.to_string();
    assert!(text.contains("/nonexistent/font.ttf"), "{text}");
    assert!(
        text.contains("fonts-dejavu-core") && text.contains(FONT_ENV),
        "{text}"
    );
    assert!(text.contains("SVG"), "{text}");
}
