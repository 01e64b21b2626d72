#pragma once
/// @file config_fields.hpp
/// How configuration structs describe themselves. Every option struct has default member initialisers with a
/// unit comment and one member template that lists its fields once:
///
///   template <class V> void fields(V& v) {
///     v.num("length", length_m, 1.0, 10000.0, "m");       // int, double or uint64, with inclusive range
///     v.flag("closed_end", closed_end);                     // bool
///     v.choice("model", model, {"os0-32", "os1-128"});      // std::string from a fixed set
///     v.vec3("translation", t, "m");                        // Eigen::Vector3d, any value
///     v.sub("forest", forest);                              // nested struct with its own fields()
///   }
///
/// Visitors (sim/scenario.cpp) use it to read YAML field by field (unknown keys and out-of-range values are
/// errors that name the key), to write the resolved configuration into manifests, and to list defaults.
