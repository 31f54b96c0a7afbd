//! Root strands through the pot: bonds along them are stronger, so a rooted pot loses less
//! matrix in the same drop — judged over replicates (pot packings), as matrix loss is chaotic.

use std::path::Path;

fn matrix_loss(dir: &Path, roots: &str, seed: u64) -> f64 {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/loop/drop-coarse.toml");
    let text = std::fs::read_to_string(&base).unwrap().replacen(
        "[drop.pot]\nradius = 0.004",
        &format!("[drop.pot]\nradius = 0.004\nseed = {seed}\n{roots}"),
        1,
    );
    let scenario = dibble::scenario::Scenario::from_str(
        &text,
        &base.display().to_string(),
        base.parent().unwrap(),
        None,
    )
    .unwrap();
    let out = dibble::experiments::run(
        &scenario,
        &dir.join(format!("{}-{seed}", roots.len())),
        &dibble::experiments::RunOptions { progress: false },
    )
    .unwrap();
    out.observables["matrix_loss_pct"].as_f64().unwrap()
}

#[test]
fn a_rooted_pot_loses_less_matrix() {
    let dir = std::env::temp_dir().join(format!("dibble-roots-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Roots sit in [drop.pot]'s parent table: written as its own table after the pot's keys.
    let rooted = "[drop.roots]\nstrands = 16\nradius = 0.005\nstrength_factor = 30.0";
    let seeds = [1u64, 2, 3, 4];
    let mean = |roots: &str| {
        seeds
            .iter()
            .map(|&s| matrix_loss(&dir, roots, s))
            .sum::<f64>()
            / seeds.len() as f64
    };
    let (bare, with_roots) = (mean(""), mean(rooted));
    assert!(
        with_roots < bare - 10.0,
        "mean matrix loss {with_roots} % with roots against {bare} % without"
    );
    std::fs::remove_dir_all(&dir).ok();
}
