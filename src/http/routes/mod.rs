//! Handlers, one module per audience.
pub mod activities;
pub mod admin;
pub mod ops;
pub mod patients;
pub mod plots;
pub mod robot_link;
pub mod robots;
pub mod tasks;
pub mod ui;
