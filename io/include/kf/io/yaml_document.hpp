#pragma once
/// @file yaml_document.hpp
/// The one way kfsim reads a YAML config file (scenario, sweep, training): exactly one document, every quoted
/// scalar closed. yaml-cpp (Debian's libyaml-cpp-dev) parses; this adds the two checks it does not make: a second
/// document after `---` is an error instead of being ignored, and a quote left open (`name: "tiny`) is an error
/// instead of swallowing the rest of the file into one string.

#include <stdexcept>
#include <string>

#include <yaml-cpp/yaml.h>

namespace kf::io {

/// A YAML text that is not one well-formed document; the message starts with "SOURCE:LINE:COLUMN: ".
class YamlError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Parses @p text (from @p source, named in errors) as one YAML document; an empty text gives a null node.
/// Throws YamlError for malformed YAML, a second document, or an unclosed quoted scalar.
YAML::Node load_yaml_document(const std::string& text, const std::string& source);

}  // namespace kf::io
