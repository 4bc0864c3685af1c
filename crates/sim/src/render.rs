//! Pictures of the swarm like the paper's Fig. 6: agents as heading triangles coloured by team,
//! the dead faded where they fell, leaders ringed, neighbour links within d_ref, attacks as lines,
//! a caption (what the stage asked, what was decided) and a legend of what is drawn; PNG
//! snapshots (plotters) and GIF animations (the `gif` crate encodes plotters-drawn frames).
//! Colours and font are the project's plotting style (`skillgraph_plot::style`).

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use skillgraph_plot::style;

use crate::config::{Boundary, Task};
use crate::env::Env;
use crate::neighbours::NONE;

/// Why a picture could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("cannot draw {path}: {message}")]
    Draw { path: String, message: String },
    #[error("cannot write {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot encode {path}: {source}")]
    Gif {
        path: String,
        source: gif::EncodingError,
    },
    #[error("nothing to render: {0}")]
    Empty(&'static str),
}

/// Picture size in pixels: the extra height holds the title, two caption lines and the legend,
/// so the arena is drawn square.
pub const SIZE: (u32, u32) = (640, 745);
/// Caption lines under the title (the space is kept when a frame has fewer).
pub const CAPTION_LINES: usize = 2;
const LEGEND_HEIGHT: u32 = 52;

/// What is drawn of one instant, copied out of an [`Env`] so an episode can be recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub title: String,
    /// Up to [`CAPTION_LINES`] lines under the title (e.g. the stage's task and decision).
    pub caption: Vec<String>,
    pub half: f64,
    pub boundary: Boundary,
    /// Agent disc radius (sets the marker size).
    pub radius: f64,
    pub pos: Vec<[f64; 2]>,
    pub vel: Vec<[f64; 2]>,
    /// 0 green / flocking, 1 red.
    pub team: Vec<u8>,
    pub alive: Vec<bool>,
    pub leader: Vec<bool>,
    /// Neighbour pairs closer than d_ref + dead-band (flocking).
    pub links: Vec<(u32, u32)>,
    /// (attacker, victim) pairs of the step (adversarial).
    pub attacks: Vec<(u32, u32)>,
}

impl Frame {
    /// Copies the env's current state.
    pub fn capture(env: &Env) -> Self {
        let cfg = env.config();
        let n = env.n_agents();
        let mut links = Vec::new();
        if let Task::Flocking(f) = &cfg.task {
            let reach = f.d_ref + f.dead_band;
            for i in 0..n {
                for (&j, &d) in env.neighbours(i).iter().zip(env.neighbour_distances(i)) {
                    if j != NONE && (j as usize) > i && d < reach {
                        links.push((i as u32, j));
                    }
                }
            }
        }
        let info = env.info();
        Self {
            title: format!(
                "{} · {} L={} · step {} · alive {}{}",
                cfg.family(),
                cfg.boundary,
                cfg.length,
                info.step,
                info.green.alive,
                if env.n_green() < n {
                    format!(" v {}", info.red.alive)
                } else {
                    String::new()
                }
            ),
            caption: Vec::new(),
            half: cfg.half(),
            boundary: cfg.boundary,
            radius: cfg.radius,
            pos: env.positions().iter().map(|p| [p.x, p.y]).collect(),
            vel: env.velocities().iter().map(|v| [v.x, v.y]).collect(),
            team: (0..n).map(|i| env.team(i) as u8).collect(),
            alive: env.alive().to_vec(),
            leader: (0..n).map(|i| i < env.n_leaders()).collect(),
            links,
            attacks: env.attacks().to_vec(),
        }
    }
}

fn draw_err(path: &Path, err: impl std::fmt::Display) -> RenderError {
    RenderError::Draw {
        path: path.display().to_string(),
        message: err.to_string(),
    }
}

const GREEN: RGBColor = style::PALETTE[2];
const RED: RGBColor = style::PALETTE[1];
const FLOCK: RGBColor = style::PALETTE[0];
const LEADER: RGBColor = style::PALETTE[4];
/// How much of its colour a dead agent keeps.
const DEAD_OPACITY: f64 = 0.25;

/// What a frame draws, each with its colour, for the legend: only what the frame holds.
fn legend(frame: &Frame) -> Vec<(&'static str, RGBAColor, bool)> {
    let two_teams = frame.team.contains(&1);
    let mut items = Vec::new();
    if two_teams {
        items.push(("team A (green)", GREEN.to_rgba(), false));
        items.push(("team B (red)", RED.to_rgba(), false));
    } else {
        items.push(("follower", FLOCK.to_rgba(), false));
    }
    if frame.leader.iter().any(|&l| l) {
        items.push(("leader (ringed)", LEADER.to_rgba(), false));
    }
    if frame.alive.iter().any(|&a| !a) {
        let faded = if two_teams { RED } else { FLOCK };
        items.push(("dead (faded)", faded.mix(DEAD_OPACITY), false));
    }
    if !frame.links.is_empty() {
        items.push(("link closer than d_ref + dead-band", FLOCK.mix(0.35), true));
    }
    if !frame.attacks.is_empty() {
        items.push((
            "attack (in the attacker's colour)",
            style::GREY.to_rgba(),
            true,
        ));
    }
    items
}

fn draw_legend<DB: DrawingBackend>(
    frame: &Frame,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font: TextStyle = (skillgraph_plot::FONT, 13).into();
    let (mut x, mut y) = (12, 10);
    for (name, color, line) in legend(frame) {
        let width = area
            .estimate_text_size(name, &font)
            .map_or(120, |(w, _)| w as i32)
            + 40;
        if x + width > SIZE.0 as i32 {
            (x, y) = (12, y + 20);
        }
        if line {
            area.draw(&PathElement::new(
                vec![(x, y), (x + 16, y)],
                color.stroke_width(2),
            ))?;
        } else {
            area.draw(&Polygon::new(
                vec![(x + 16, y), (x, y - 6), (x, y + 6)],
                color.filled(),
            ))?;
        }
        area.draw(&Text::new(name, (x + 22, y - 7), font.clone()))?;
        x += width;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    frame: &Frame,
    root: &DrawingArea<DB, Shift>,
    path: &Path,
) -> Result<(), RenderError> {
    skillgraph_plot::ensure_font();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let err = |e| draw_err(path, e);
    let mut area = root
        .titled(&frame.title, (skillgraph_plot::FONT, 18))
        .map_err(err)?;
    for i in 0..CAPTION_LINES {
        let line = frame.caption.get(i).map_or(" ", String::as_str);
        area = area
            .titled(
                line,
                (skillgraph_plot::FONT, 14)
                    .into_font()
                    .color(&BLACK.mix(0.75)),
            )
            .map_err(err)?;
    }
    let (arena, key) = area.split_vertically(area.dim_in_pixel().1 - LEGEND_HEIGHT);
    draw_legend(frame, &key).map_err(err)?;
    let h = frame.half;
    let mut chart = ChartBuilder::on(&arena)
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(-h..h, -h..h)
        .map_err(|e| draw_err(path, e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .label_style((skillgraph_plot::FONT, 12))
        .draw()
        .map_err(|e| draw_err(path, e))?;
    let wall = if frame.boundary == Boundary::Fixed {
        BLACK.stroke_width(3)
    } else {
        BLACK.mix(0.3).stroke_width(1)
    };
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(-h, -h), (h, -h), (h, h), (-h, h), (-h, -h)],
            wall,
        )))
        .map_err(|e| draw_err(path, e))?;
    let p = |i: u32| (frame.pos[i as usize][0], frame.pos[i as usize][1]);
    // Links and attacks across the periodic seam would span the arena: skip those.
    let short = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < h && (a.1 - b.1).abs() < h;
    chart
        .draw_series(
            frame
                .links
                .iter()
                .filter(|&&(i, j)| short(p(i), p(j)))
                .map(|&(i, j)| PathElement::new(vec![p(i), p(j)], FLOCK.mix(0.35))),
        )
        .map_err(|e| draw_err(path, e))?;
    chart
        .draw_series(
            frame
                .attacks
                .iter()
                .filter(|&&(k, i)| short(p(k), p(i)))
                .map(|&(k, i)| {
                    let color = if frame.team[k as usize] == 0 {
                        GREEN
                    } else {
                        RED
                    };
                    PathElement::new(vec![p(k), p(i)], color.mix(0.6).stroke_width(1))
                }),
        )
        .map_err(|e| draw_err(path, e))?;
    let size = (frame.radius * 1.6).max(h / 45.0);
    let two_teams = frame.team.contains(&1);
    let markers = (0..frame.pos.len()).map(|i| {
        let [x, y] = frame.pos[i];
        let [vx, vy] = frame.vel[i];
        let speed = (vx * vx + vy * vy).sqrt();
        let (ux, uy) = if speed > 1e-9 {
            (vx / speed, vy / speed)
        } else {
            (1.0, 0.0)
        };
        let s = if frame.leader[i] { 1.5 * size } else { size };
        let tip = (x + ux * s * 1.4, y + uy * s * 1.4);
        let left = (
            x - ux * s * 0.8 - uy * s * 0.7,
            y - uy * s * 0.8 + ux * s * 0.7,
        );
        let right = (
            x - ux * s * 0.8 + uy * s * 0.7,
            y - uy * s * 0.8 - ux * s * 0.7,
        );
        let color = if frame.leader[i] {
            LEADER
        } else if !two_teams {
            FLOCK
        } else if frame.team[i] == 0 {
            GREEN
        } else {
            RED
        };
        let opacity = if frame.alive[i] { 1.0 } else { DEAD_OPACITY };
        Polygon::new(vec![tip, left, right], color.mix(opacity).filled())
    });
    chart.draw_series(markers).map_err(|e| draw_err(path, e))?;
    chart
        .draw_series(
            (0..frame.pos.len())
                .filter(|&i| frame.leader[i])
                .map(|i| Circle::new((frame.pos[i][0], frame.pos[i][1]), 9, BLACK.stroke_width(2))),
        )
        .map_err(|e| draw_err(path, e))?;
    Ok(())
}

/// Draws one frame into a PNG file.
pub fn png(frame: &Frame, path: &Path) -> Result<(), RenderError> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    draw(frame, &root, path)?;
    root.present().map_err(|e| draw_err(path, e))
}

/// Draws one frame into an RGB buffer: `SIZE.1` rows of `SIZE.0` pixels, 3 bytes each.
pub fn rgb(frame: &Frame) -> Result<Vec<u8>, RenderError> {
    let mut buffer = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let path = Path::new("rgb buffer");
        let root = BitMapBackend::with_buffer(&mut buffer, SIZE).into_drawing_area();
        draw(frame, &root, path)?;
        root.present().map_err(|e| draw_err(path, e))?;
    }
    Ok(buffer)
}

/// Draws the env's current state into a PNG file.
pub fn snapshot(env: &Env, path: &Path) -> Result<(), RenderError> {
    png(&Frame::capture(env), path)
}

/// Writes an animated GIF of `frames`, `delay_cs` hundredths of a second per frame, looping.
pub fn gif(frames: &[Frame], path: &Path, delay_cs: u16) -> Result<(), RenderError> {
    if frames.is_empty() {
        return Err(RenderError::Empty("no frames"));
    }
    let io = |source| RenderError::Io {
        path: path.display().to_string(),
        source,
    };
    let enc = |source| RenderError::Gif {
        path: path.display().to_string(),
        source,
    };
    let file = BufWriter::new(File::create(path).map_err(io)?);
    let (w, h) = (SIZE.0 as u16, SIZE.1 as u16);
    let mut encoder = gif::Encoder::new(file, w, h, &[]).map_err(enc)?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(enc)?;
    let mut buffer = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    for frame in frames {
        {
            let root = BitMapBackend::with_buffer(&mut buffer, SIZE).into_drawing_area();
            draw(frame, &root, path)?;
            root.present().map_err(|e| draw_err(path, e))?;
        }
        let mut image = gif::Frame::from_rgb_speed(w, h, &buffer, 10);
        image.delay = delay_cs;
        encoder.write_frame(&image).map_err(enc)?;
    }
    Ok(())
}
