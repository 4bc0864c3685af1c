//! Integration tests of the HTTP service: one binary; each test starts the real server on a
//! free port with a fresh data directory (`helpers::spawn_app`) or runs the binary as a child.

mod act;
mod admission;
mod auth;
mod bad_input;
mod durability;
mod health;
mod helpers;
mod hrl;
mod jobs;
mod library;
mod limits;
mod openapi;
mod outcome;
mod paper;
mod readme;
mod replicas;
mod scenario;
mod weights;
