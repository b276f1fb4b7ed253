//! The paper's figures from a per-step record (issue 11): the SVGs parse and hold the groups a
//! reader looks for (matched and unmatched scan points with the record's counts, the ghost
//! highlight exactly where the truth says, one band and one label per line, the pose ellipse, a
//! particle filter's cloud with dots by weight),
//! real-log runs draw no truth layer, PNGs decode at the SVG's size, and bad input is an error
//! that names what is wrong.

mod fixture;

use smartrob_explore::output::figures::png::svg_to_png;
use smartrob_explore::output::figures::record::{point_matched, RunSteps};
use smartrob_explore::output::figures::{draw_figures, write_figures, FigureOptions, Raster};

fn parse(svg: &str) -> roxmltree::Document<'_> {
    roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("the SVG does not parse: {e}"))
}

/// The groups with a class, and how many elements each holds.
fn groups<'a>(doc: &'a roxmltree::Document<'a>, class: &str) -> Vec<roxmltree::Node<'a, 'a>> {
    doc.descendants().filter(|n| n.has_tag_name("g") && n.attribute("class") == Some(class)).collect()
}

fn count_children(nodes: &[roxmltree::Node<'_, '_>]) -> usize {
    nodes.iter().map(|g| g.children().filter(|c| c.is_element()).count()).sum()
}

#[test]
fn fig5_colours_each_point_as_the_record_labels_it() {
    let dir = fixture::write(&fixture::temp_dir("fig5"), "full", true);
    let record = RunSteps::read(&dir).unwrap();
    let steps = vec![0, 41, 59];
    let figs = draw_figures(&record, &FigureOptions { steps: Some(steps.clone()) }).unwrap();
    assert_eq!(figs.fig5_steps, steps);
    let doc = parse(&figs.fig5);
    for &n in &steps {
        let panel = doc
            .descendants()
            .find(|d| d.attribute("id") == Some(format!("step-{n}").as_str()))
            .unwrap_or_else(|| panic!("no panel for step {n}"));
        let s = &record.steps[n];
        let expect = |want: Option<bool>| (0..s.points_robot.len()).filter(|&i| point_matched(s, i) == want).count();
        let in_panel = |class: &str| {
            let g: Vec<_> = panel.descendants().filter(|d| d.attribute("class") == Some(class)).collect();
            assert_eq!(g.len(), 1, "step {n}: one {class} group");
            g[0].children().filter(|c| c.is_element()).count()
        };
        assert_eq!(in_panel("points-matched"), expect(Some(true)), "step {n}: matched points");
        assert_eq!(in_panel("points-unmatched"), expect(Some(false)), "step {n}: unmatched points");
        assert_eq!(in_panel("points-loose"), expect(None), "step {n}: points on no segment");
    }
    // Step 41 is inside the fixture's association failure: every point there is unmatched.
    assert!(record.steps[41].segments.iter().all(|s| !s.matched));
    // Chosen automatically, the panels land on the run's events and end at the last step.
    let auto = draw_figures(&record, &FigureOptions::default()).unwrap();
    assert!(auto.fig5_steps.len() >= 4 && auto.fig5_steps.len() <= 6, "{:?}", auto.fig5_steps);
    assert_eq!(*auto.fig5_steps.last().unwrap(), fixture::STEPS - 1);
    assert!(auto.fig5_steps.contains(&30), "the chain closes at step 30: {:?}", auto.fig5_steps);
    assert!(auto.fig5_steps.contains(&40), "matching fails from step 40: {:?}", auto.fig5_steps);
    let doc = parse(&auto.fig5);
    assert!(count_children(&groups(&doc, "open-ends")) > 0, "the open ends before step 30 are drawn");
    assert!(count_children(&groups(&doc, "chains")) > 0, "chains are drawn");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fig6_highlights_the_ghost_of_the_simplified_filter_only() {
    for (filter, ghosts) in [("simplified", vec!["9"]), ("full", vec![])] {
        let dir = fixture::write(&fixture::temp_dir(&format!("fig6-{filter}")), filter, true);
        let record = RunSteps::read(&dir).unwrap();
        let figs = draw_figures(&record, &FigureOptions::default()).unwrap();
        let doc = parse(&figs.fig6);
        let found: Vec<&str> = doc
            .descendants()
            .filter(|n| n.attribute("class") == Some("ghost"))
            .filter(|n| n.ancestors().all(|a| a.attribute("id") != Some("inset")))
            .filter_map(|n| n.attribute("data-line"))
            .collect();
        assert_eq!(found, ghosts, "{filter}: ghost segments in the main map");
        let inset = doc.descendants().find(|n| n.attribute("id") == Some("inset"));
        assert_eq!(inset.is_some(), !ghosts.is_empty(), "{filter}: a detail inset exactly when there is a ghost");
        assert!(!groups(&doc, "truth").is_empty(), "{filter}: the truth is drawn");
        // The fixture's ghost is born at step 25; fig7 shows that step when there is one.
        assert_eq!(figs.fig7_step == 25, filter == "simplified", "{filter}: fig7 at step {}", figs.fig7_step);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn fig7_has_a_band_and_a_label_per_line_and_the_pose_ellipse() {
    let dir = fixture::write(&fixture::temp_dir("fig7"), "full", true);
    let record = RunSteps::read(&dir).unwrap();
    let figs = draw_figures(&record, &FigureOptions { steps: Some(vec![12]) }).unwrap();
    assert_eq!(figs.fig7_step, 12);
    let doc = parse(&figs.fig7);
    let lines = record.lines_at(12);
    assert_eq!(count_children(&groups(&doc, "bands")), lines.len(), "one band per map line");
    let labels: Vec<String> = groups(&doc, "line-labels")[0]
        .children()
        .filter(|c| c.is_element())
        .map(|c| c.text().unwrap_or("").to_string())
        .collect();
    let ids: Vec<String> = lines.keys().map(u32::to_string).collect();
    assert_eq!(labels, ids, "every wall labelled by its id");
    assert_eq!(count_children(&groups(&doc, "matched-walls")), 4, "all four walls matched at step 12");
    let ellipse: Vec<_> = doc.descendants().filter(|n| n.attribute("class") == Some("pose-ellipse")).collect();
    assert_eq!(ellipse.len(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fig7_draws_the_particle_cloud_with_dots_by_weight() {
    let dir = fixture::write(&fixture::temp_dir("fig7-particles"), "particle", true);
    let record = RunSteps::read(&dir).unwrap();
    let figs = draw_figures(&record, &FigureOptions { steps: Some(vec![12]) }).unwrap();
    let doc = parse(&figs.fig7);
    let cloud = record.steps[12].particles.as_ref().unwrap();
    let dots: Vec<f64> = groups(&doc, "particles")
        .iter()
        .flat_map(|g| g.children().filter(|c| c.is_element()))
        .map(|c| c.attribute("r").unwrap().parse().unwrap())
        .collect();
    assert_eq!(dots.len(), cloud.len(), "one dot per particle");
    let heaviest = cloud.iter().enumerate().max_by(|a, b| a.1[3].total_cmp(&b.1[3])).unwrap().0;
    let lightest = cloud.iter().enumerate().min_by(|a, b| a.1[3].total_cmp(&b.1[3])).unwrap().0;
    assert!(dots[heaviest] > dots[lightest], "dot radius follows the weight: {} vs {}", dots[heaviest], dots[lightest]);
    assert!(figs.fig7.contains("particle (area ∝ weight)"), "the legend names the particles");
    let plain = draw_figures(
        &RunSteps::read(&fixture::write(&dir.join("ekf"), "full", true)).unwrap(),
        &FigureOptions { steps: Some(vec![12]) },
    )
    .unwrap();
    assert!(groups(&parse(&plain.fig7), "particles").is_empty(), "an EKF record has no particle layer");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_real_log_run_draws_no_truth() {
    let dir = fixture::write(&fixture::temp_dir("fig-log"), "full", false);
    let record = RunSteps::read(&dir).unwrap();
    let figs = draw_figures(&record, &FigureOptions::default()).unwrap();
    for (name, svg) in figs.named() {
        let doc = parse(svg);
        assert!(groups(&doc, "truth").is_empty(), "{name}: no truth layer for a log");
        assert!(groups(&doc, "ghosts").iter().all(|g| g.children().count() == 0), "{name}: no ghosts");
        assert!(!svg.contains("true walls") && !svg.contains("true path"), "{name}: no truth in the legend");
        assert!(doc.descendants().all(|n| n.attribute("class") != Some("true-path")), "{name}: no true path");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn pngs_decode_at_the_size_of_their_svg() {
    let dir = fixture::write(&fixture::temp_dir("fig-png"), "simplified", true);
    let record = RunSteps::read(&dir).unwrap();
    let out = dir.join("figures");
    let (figs, written) = write_figures(&record, &FigureOptions::default(), &out, Raster::SvgAndPng).unwrap();
    assert_eq!(written.len(), 6);
    for (stem, svg) in figs.named() {
        let doc = parse(svg);
        let root = doc.root_element();
        let w: f64 = root.attribute("width").unwrap().parse().unwrap();
        let h: f64 = root.attribute("height").unwrap().parse().unwrap();
        let bytes = std::fs::read(out.join(format!("{stem}.png"))).unwrap();
        let img = resvg::tiny_skia::Pixmap::decode_png(&bytes).unwrap();
        assert_eq!((img.width(), img.height()), (w.ceil() as u32, h.ceil() as u32), "{stem}.png size");
        // Not blank: the map's blue and the background's white are both there.
        let px = img.pixels();
        let blue = px.iter().filter(|p| p.blue() > 150 && p.red() < 60 && p.green() < 150).count();
        let white = px.iter().filter(|p| p.red() == 255 && p.green() == 255 && p.blue() == 255).count();
        assert!(blue > 100 && white > px.len() / 4, "{stem}.png: {blue} blue, {white} white pixels");
    }
    let err = svg_to_png("<svg", "broken").unwrap_err().to_string();
    assert!(err.contains("broken") && err.contains("does not parse"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_an_error_naming_what_is_wrong() {
    let dir = fixture::write(&fixture::temp_dir("fig-bad"), "full", true);
    let record = RunSteps::read(&dir).unwrap();
    let err = draw_figures(&record, &FigureOptions { steps: Some(vec![3, 999]) }).unwrap_err().to_string();
    assert!(err.contains("step 999") && err.contains("0 to 59"), "{err}");
    // A record whose third line is cut off.
    let path = dir.join("cut.jsonl");
    let text = {
        use std::io::Read;
        let mut s = String::new();
        flate2::read::GzDecoder::new(std::fs::File::open(dir.join("steps.jsonl.gz")).unwrap())
            .read_to_string(&mut s)
            .unwrap();
        s
    };
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(&path, format!("{}\n{}\n{}\n", lines[0], lines[1], &lines[2][..40])).unwrap();
    let err = RunSteps::read(&path).unwrap_err().to_string();
    assert!(err.contains("cut.jsonl:3"), "{err}");
    std::fs::write(&path, format!("{}\n", lines[0])).unwrap();
    let err = RunSteps::read(&path).unwrap_err().to_string();
    assert!(err.contains("no steps"), "{err}");
    let err = RunSteps::read(&dir.join("missing")).unwrap_err().to_string();
    assert!(err.contains("missing"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
