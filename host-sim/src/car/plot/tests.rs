//! Tests of the pictures.

use super::agents::collisions;
use super::heat::Scale;
use super::pen::num;
use super::style::*;
use super::*;
use crate::car::world::{run, Rollout, Run, Step};
use crate::chart::register_first_font;
use mpc_core::{features::feature_values, AgentPosition, Libm, State, Weights};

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
            wind: None,
        },
        Panel {
            title: "paper surrogate".into(),
            rollout: p,
            wind: None,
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
        steps + 1,
        "one outlined robot marker per step, and the legend's"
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
        wind: None,
    }];
    let svg = svg_string(&sc, &panel, None).expect("draws");
    assert_eq!(t.outcomes.len(), 2);
    assert!(svg.contains("outcome A (p = 0.5)") && svg.contains("outcome B (p = 0.5)"));
    let robot = format!("stroke=\"{}\"", hex(ROBOT_OUTLINE));
    // One per step, and the legend's.
    assert_eq!(count(&svg, &robot), 2 * sc.steps + 1);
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
        wind: None,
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
            wind: None,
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
        wind: None,
    };
    let fig = Figure::new(&sc, std::slice::from_ref(&panel)).expect("figure");
    let heat = &fig.panels[0].heat;
    assert_eq!(heat.values.len(), heat.nx * heat.ny);
    // It shows the step of the closest approach to the human: no step is closer in
    // the collision bump's scaled distance, and it is not the start.
    let steps = &t.outcomes[0].steps;
    let scaled = |s: &Step| {
        let ex = f64::from(s.robot[0] - s.others[0][0]) / sc.model.collision_dx;
        let ey = f64::from(s.robot[1] - s.others[0][1]) / sc.model.collision_dy;
        ex * ex + ey * ey
    };
    assert_eq!(heat.outcome, 0);
    assert!(heat.t > 0, "the closest approach is later than t = 0");
    assert!(steps.iter().all(|s| scaled(s) >= scaled(&steps[heat.t])));
    let step = &steps[heat.t];
    assert_eq!(heat.v, step.robot[2]);
    // The human there is the only other car; the collision bump around it is the
    // most expensive place on the map.
    let human = [step.others[0][0], step.others[0][1]];
    assert_eq!(heat.others, vec![(human, false)]);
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
    assert_eq!(num(-1e-8), "0");
    assert_eq!(num(-2e-6), "-0.000002");
    assert_eq!(num(12.345), "12.3");
    assert_eq!(crate::chart::tick_label(-0.0001), "-0.0001");
    assert_eq!(crate::chart::tick_label(-0.2), "-0.2");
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

/// Every `font-size` of an SVG.
fn font_sizes(svg: &str) -> Vec<f64> {
    svg.split("font-size=\"")
        .skip(1)
        .map(|rest| {
            rest.split('"')
                .next()
                .unwrap_or("")
                .parse()
                .expect("a number")
        })
        .collect()
}

/// The contents of every text element of an SVG.
fn texts(svg: &str) -> Vec<String> {
    let texts = crate::chart::svg_texts(svg).into_iter();
    texts.map(|t| t.text).collect()
}

/// Whether a text shows a whole number with a decimal point (`1.0`, `20.0`).
fn has_point_zero(text: &str) -> bool {
    let b = text.as_bytes();
    (0..b.len().saturating_sub(1)).any(|i| {
        b[i] == b'.'
            && b[i + 1] == b'0'
            && i > 0
            && b[i - 1].is_ascii_digit()
            && !b.get(i + 2).is_some_and(u8::is_ascii_digit)
    })
}

#[test]
fn text_is_readable_and_the_pictures_fit_a_screen() {
    for name in ["finite-horizon", "local-opt", "replanning"] {
        let sc = scenario(name);
        let (t, p) = pair(&sc);
        let (w, h) = natural_size(&sc, &panels(&t, &p)).expect("size");
        assert!((1100..=1700).contains(&w), "{name}: {w} px wide");
        assert!(h <= 2000, "{name}: {h} px high");
        let svg = svg_string(&sc, &panels(&t, &p), None).expect("draws");
        let sizes = font_sizes(&svg);
        assert_eq!(sizes.len(), count(&svg, "<text"), "every text has a size");
        let smallest = sizes.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(smallest >= 12.0, "{name}: text of {smallest} px");
        // Labels: no whole number with a point (`1.0`); the time axis counts steps.
        let texts = texts(&svg);
        let bad: Vec<&String> = texts.iter().filter(|t| has_point_zero(t)).collect();
        assert!(bad.is_empty(), "{name}: {bad:?}");
        assert!(texts.iter().any(|t| t == "t (steps)"), "{name}");
        for k in [
            "speed v",
            "acceleration (control",
            "steering (control",
            "true stage cost",
        ] {
            assert!(
                texts.iter().any(|t| t.starts_with(k)),
                "{name}: no `{k}` chart"
            );
        }
        // Nothing is drawn beyond the picture's edges.
        for x in svg.split(" x=\"").skip(1) {
            let x: f64 = x.split('"').next().unwrap_or("").parse().expect("x");
            assert!((0.0..=f64::from(w)).contains(&x), "{name}: x = {x} of {w}");
        }
    }
    assert!(has_point_zero("t = 1.0") && has_point_zero("20.0"));
    assert!(!has_point_zero("0.05") && !has_point_zero("1.05") && !has_point_zero("v 1"));
}

#[test]
fn a_collision_is_marked_on_the_map_and_over_time_and_only_then() {
    let sc = scenario("finite-horizon");
    // Speed alone: the robot drives into the slow human ahead.
    let mut speed = vec![0.0; sc.num_features()];
    speed[0] = 1.0;
    let crash = rollout(&sc, &speed);
    let hits = collisions(&sc, &crash.outcomes[0]);
    assert!(!hits.is_empty(), "the speed-only robot collides");
    let one = [Panel {
        title: "speed only".into(),
        rollout: &crash,
        wind: None,
    }];
    let svg = svg_string(&sc, &one, None).expect("draws");
    let red = hex(COLLISION);
    // A ring per step in collision on the map and one in the legend.
    assert_eq!(count(&svg, &format!("stroke=\"{red}\"")), hits.len() + 1);
    // A band per step in collision on each chart over time and one in the legend.
    let charts = 4;
    assert_eq!(
        count(&svg, &format!("opacity=\"0.25\" fill=\"{red}\"")),
        charts * hits.len() + 1
    );
    let first = hits[0];
    assert!(svg.contains(&format!("collision t={first}")), "labelled");
    // Neither the true cost nor the paper's surrogate collides: no red at all.
    let (t, p) = pair(&sc);
    for r in [&t, &p] {
        assert!(collisions(&sc, &r.outcomes[0]).is_empty());
    }
    let svg = svg_string(&sc, &panels(&t, &p), None).expect("draws");
    assert_eq!(count(&svg, &red), 0);
    assert!(!svg.contains("collision t="));
}

#[test]
fn the_wind_is_an_arrow_with_its_strength_when_it_blows() {
    let sc = scenario("finite-horizon");
    let wind = crate::car::world::wind_sequence(&sc, 3);
    let mut r = Run::new(&sc, &sc.true_weights, sc.robot.start.nominal());
    r.record = true;
    r.wind = Some(&wind);
    let blown = run(&r).expect("runs");
    let one = [Panel {
        title: "true cost".into(),
        rollout: &blown,
        wind: Some(&wind),
    }];
    let svg = svg_string(&sc, &one, None).expect("draws");
    let mean = wind.iter().map(|w| f64::from(*w)).sum::<f64>() / wind.len() as f64;
    let label = format!("wind {} (mean", num(mean));
    assert_eq!(count(&svg, &label), 1, "one arrow label per map");
    assert!(
        svg.contains("wind (lateral speed)"),
        "and a chart over time"
    );
    // Arrow: its shaft and its head.
    assert_eq!(count(&svg, &format!("stroke=\"{}\"", hex(WIND))), 2);
    // Without wind: none of it.
    let calm = rollout(&sc, &sc.true_weights);
    let one = [Panel {
        title: "true cost".into(),
        rollout: &calm,
        wind: None,
    }];
    let svg = svg_string(&sc, &one, None).expect("draws");
    assert!(!svg.contains("wind") && !svg.contains(&hex(WIND)));
}
