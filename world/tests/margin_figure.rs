//! `world_node plot` of a `simulate --margin` run draws the robust margin figure (SVG and
//! PNG) and lists it in report.html; a run without `--margin` has neither.

use formation_core::Scenario;
use formation_world::plot::margin_chart::MARGIN_FIGURE;
use formation_world::plot::{plot_run, PlotOptions};
use formation_world::sim::{simulate, SimOptions};

#[test]
fn the_margin_figure_is_drawn_only_for_a_run_with_margin() {
    let s = Scenario::from_toml_str(include_str!("../../scenarios/example2.toml")).unwrap();
    for margin in [true, false] {
        let dir = std::env::temp_dir().join(format!("margin_fig_{margin}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let options = SimOptions {
            t_final: Some(3.0),
            out_dir: Some(dir.clone()),
            margin,
            ..SimOptions::default()
        };
        simulate(&s, &options).unwrap();
        plot_run(&dir, &PlotOptions::default()).unwrap();
        let stem = MARGIN_FIGURE.0;
        let svg = dir.join(format!("{stem}.svg"));
        assert_eq!(svg.exists(), margin);
        assert_eq!(dir.join(format!("{stem}.png")).exists(), margin);
        let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
        assert_eq!(html.contains(&format!("{stem}.svg")), margin);
        if margin {
            let text = std::fs::read_to_string(&svg).unwrap();
            assert!(text.contains("certified lower bound over Omega"));
            assert!(text.contains("realised lambda_2"));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
