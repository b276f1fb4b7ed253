//! End-to-end tests of smartrob, in one test binary (one link step on small machines).

mod cli;
mod exploration;
mod floors;
mod tune_cli;
mod worlds_cli;
