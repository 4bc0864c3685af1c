//! `library atlas`: measure every library skill, and the blends of neighbouring classes, over
//! each family's feature box and write the outcome atlas (docs/answers.md).

use anyhow::Context;

use super::LibraryAtlasArgs;
use crate::cli::InputError;
use crate::graph::manifest::Library;
use crate::marl::atlas::{atlas_episodes, ATLAS_FILE, ATLAS_SEEDS};
use crate::sim::Family;

pub fn atlas(args: LibraryAtlasArgs) -> anyhow::Result<()> {
    let library = Library::load(&args.dir).map_err(|e| InputError::new(format!("--dir: {e}")))?;
    let out = args.out.unwrap_or_else(|| args.dir.join(ATLAS_FILE));
    let atlas = crate::lab::atlas::build(&library, &args.dir)?;
    atlas
        .save(&out)
        .with_context(|| format!("writing {}", out.display()))?;
    for grid in &atlas.grids {
        let family = Family::parse(&grid.family)?;
        let axes: Vec<String> = grid
            .axes
            .iter()
            .map(|a| {
                let v: Vec<String> = a.values.iter().map(|x| format!("{x}")).collect();
                format!("{} {{{}}}", a.feature, v.join(", "))
            })
            .collect();
        let entries: Vec<_> = atlas
            .entries
            .iter()
            .filter(|e| e.family == grid.family)
            .collect();
        let cells: usize = entries.iter().map(|e| e.cells.len()).sum();
        let passed: usize = entries
            .iter()
            .flat_map(|e| &e.cells)
            .filter(|c| c.passed)
            .count();
        println!(
            "{}: grid {}; {} skills and {} blends, {cells} cells ({passed} pass the bar), {} episodes a cell, seeds {}…",
            grid.family,
            axes.join(" × "),
            entries.iter().filter(|e| e.members.len() == 1).count(),
            entries.iter().filter(|e| e.members.len() > 1).count(),
            atlas_episodes(family),
            ATLAS_SEEDS.start
        );
    }
    let bytes = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
    println!("atlas_wall_s {:.1} s", atlas.wall_s);
    println!(
        "atlas_cells {} cells",
        atlas.entries.iter().map(|e| e.cells.len()).sum::<usize>()
    );
    println!("wrote {} ({} KB)", out.display(), bytes / 1024);
    Ok(())
}
