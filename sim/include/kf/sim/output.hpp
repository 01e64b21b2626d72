#pragma once
/// @file output.hpp
/// The staged-output helpers now live in kf_io (kf/io/output.hpp), so writing and reading datasets does not need
/// the simulator; this header re-exports them into kf::sim for the simulator's and the runner's code.

#include "kf/io/output.hpp"

namespace kf::sim {

using io::check_output;
using io::install_interrupt_handlers;
using io::interrupt_signal;
using io::Interrupted;
using io::normalise_output_path;
using io::OutFile;
using io::OutputError;
using io::OutputKind;
using io::remove_stale_staging;
using io::StagedOutput;
using io::staging_path;
using io::throw_if_interrupted;
using io::write_file;

}  // namespace kf::sim
