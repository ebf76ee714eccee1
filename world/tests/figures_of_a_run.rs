//! `world_node plot` on a real run: every figure of the paper as SVG and PNG (read back:
//! right size, not blank), report.html listing every figure with the summary's numbers (at
//! 5 significant digits), and bad input refused without writing anything.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use formation_core::Scenario;
use formation_world::plot::{plot_run, PlotOptions, FIGURES};
use formation_world::report::{significant, HTML_DIGITS};
use formation_world::sim::{simulate, SimOptions, Summary};

fn example2_run(name: &str, t_final: f64) -> (PathBuf, Summary) {
    let dir = std::env::temp_dir().join(format!("figures_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let s = Scenario::from_toml_str(include_str!("../../scenarios/example2.toml")).unwrap();
    let options = SimOptions {
        t_final: Some(t_final),
        out_dir: Some(dir.clone()),
        ..SimOptions::default()
    };
    let summary = simulate(&s, &options).unwrap();
    (dir, summary)
}

/// Width and height the SVG declares.
fn svg_size(svg: &str) -> (u32, u32) {
    let attr = |name: &str| -> u32 {
        let start = svg.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
        let end = start + svg[start..].find('"').unwrap();
        svg[start..end].parse().unwrap()
    };
    (attr("width"), attr("height"))
}

/// Size, distinct colours and the share of non-white pixels of a PNG.
fn png_stats(path: &Path) -> (u32, u32, usize, f64) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(channels).collect();
    let colours: HashSet<&[u8]> = pixels.iter().copied().collect();
    let ink = pixels.iter().filter(|p| p[..3] != [255, 255, 255]).count();
    (
        info.width,
        info.height,
        colours.len(),
        ink as f64 / pixels.len() as f64,
    )
}

#[test]
fn every_figure_has_a_png_of_its_svgs_size_that_is_not_blank() {
    let (dir, _) = example2_run("png", 5.0);
    plot_run(&dir, &PlotOptions::default()).unwrap();
    for (stem, _) in FIGURES {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("example2"),
            "{stem}"
        );
        let (w, h, colours, ink) = png_stats(&dir.join(format!("{stem}.png")));
        assert_eq!((w, h), svg_size(&svg), "{stem}.png size");
        assert!(colours > 30, "{stem}.png has {colours} colours");
        assert!(ink > 0.01, "{stem}.png: {:.3}% drawn", 100.0 * ink);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn report_html_shows_every_figure_and_the_summarys_key_numbers() {
    let (dir, summary) = example2_run("html", 5.0);
    plot_run(&dir, &PlotOptions::default()).unwrap();
    let page = std::fs::read_to_string(dir.join("report.html")).unwrap();
    for (stem, _) in FIGURES {
        for ext in ["svg", "png"] {
            let name = format!("{stem}.{ext}");
            assert!(
                page.contains(&format!("\"{name}\"")),
                "{name} not referenced"
            );
            assert!(dir.join(&name).is_file(), "{name} referenced but missing");
        }
    }
    for number in [
        summary.min_distance,
        summary.d_s,
        summary.min_algebraic_connectivity,
        summary.final_formation_error,
        summary.final_velocity_disagreement,
        summary.max_input_norm,
        summary.lyapunov_initial,
    ] {
        // At 5 significant digits; summary.json keeps full precision.
        let shown = significant(number, HTML_DIGITS);
        assert!(page.contains(&shown), "{shown} ({number}) missing");
    }
    assert!(
        page.contains(&format!("<td>{}</td>", summary.steps))
            || page.contains(&summary.steps.to_string())
    );
    // Offline: nothing fetched from elsewhere, no script.
    assert!(!page.contains("http://") && !page.contains("https://") && !page.contains("<script"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn snapshots_show_the_graph_the_run_had_at_each_chosen_time() {
    let (dir, summary) = example2_run("snap", 5.0);
    let records = formation_world::plot::RunRecords::load(&dir).unwrap();
    let shots = records.snapshots(&[0.0, 0.5, 5.0]).unwrap();
    let counts: Vec<usize> = shots.iter().map(|s| s.graph.len()).collect();
    // Example 2 starts on its 5-edge tree and ends with the edge count the summary states.
    assert_eq!(counts[0], 5);
    assert_eq!(counts[2], summary.final_edge_count);
    assert!(counts[1] > 5, "edges added by t = 0.5: {counts:?}");
    assert!(shots[1].graph.values().any(|e| e.added && !e.formation));
    assert_eq!(shots[1].step, 50);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_snapshot_times_and_incomplete_run_folders_are_refused_and_nothing_is_written() {
    let (dir, _) = example2_run("bad", 1.0);
    let refused = |times: &[f64]| {
        let options = PlotOptions {
            snapshot_times: Some(times.to_vec()),
        };
        plot_run(&dir, &options).unwrap_err().to_string()
    };
    assert!(refused(&[0.0, 7.0]).starts_with("--snapshot-times: 7 is not a time of the run"));
    assert!(refused(&[f64::NAN]).starts_with("--snapshot-times:"));
    assert!(refused(&[]).starts_with("--snapshot-times: 0 times"));
    let err = formation_world::plot::parse_times("1,x")
        .unwrap_err()
        .to_string();
    assert_eq!(err, "--snapshot-times: 'x' is not a number");
    std::fs::remove_file(dir.join("edges.csv")).unwrap();
    let err = plot_run(&dir, &PlotOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("--run: ") && err.contains("edges.csv"),
        "{err}"
    );
    let written: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| !n.ends_with(".csv") && n != "summary.json")
        .collect();
    assert!(written.is_empty(), "written anyway: {written:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
