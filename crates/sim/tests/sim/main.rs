//! Behaviour of the swarm simulator (docs/simulator.md): hand-computed steps, attack geometry,
//! rewards, properties, scripted red, rendering. One test binary, one module per topic.

mod adversarial;
mod config;
mod dynamics;
mod helpers;
mod observation;
mod properties;
mod render;
mod rewards;
mod scenario;
