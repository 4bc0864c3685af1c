//! Pictures of the swarm like the paper's Fig. 6: agents as heading triangles coloured by team,
//! leaders ringed, neighbour links within d_ref, attacks as lines; PNG snapshots (plotters) and
//! GIF animations (the `gif` crate encodes plotters-drawn frames).

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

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

/// Picture size in pixels: the extra height holds the caption, so the arena is drawn square.
pub const SIZE: (u32, u32) = (640, 655);

/// What is drawn of one instant, copied out of an [`Env`] so an episode can be recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub title: String,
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

const GREEN: RGBColor = RGBColor(20, 140, 40);
const RED: RGBColor = RGBColor(200, 30, 30);
const FLOCK: RGBColor = RGBColor(30, 90, 200);
const LEADER: RGBColor = RGBColor(240, 150, 0);
const DEAD: RGBColor = RGBColor(170, 170, 170);

fn draw<DB: DrawingBackend>(
    frame: &Frame,
    root: &DrawingArea<DB, Shift>,
    path: &Path,
) -> Result<(), RenderError> {
    skillgraph_plot::ensure_font();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let h = frame.half;
    let mut chart = ChartBuilder::on(root)
        .caption(&frame.title, (skillgraph_plot::FONT, 18))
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
        let color = if !frame.alive[i] {
            DEAD
        } else if frame.leader[i] {
            LEADER
        } else if !two_teams {
            FLOCK
        } else if frame.team[i] == 0 {
            GREEN
        } else {
            RED
        };
        Polygon::new(vec![tip, left, right], color.filled())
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
