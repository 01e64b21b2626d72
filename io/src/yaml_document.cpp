#include "kf/io/yaml_document.hpp"

#include <vector>

namespace kf::io {
namespace {

std::string where(const std::string& source, const YAML::Mark& mark) {
  return source + ":" + std::to_string(mark.line + 1) + ":" + std::to_string(mark.column + 1) + ": ";
}

/// True if the quoted scalar that starts at @p pos (its opening quote) is closed in @p text. Double quotes end
/// at an unescaped '"' (backslash escapes), single quotes at a "'" that is not doubled.
bool quote_closed(const std::string& text, std::size_t pos) {
  const char q = text[pos];
  for (std::size_t i = pos + 1; i < text.size(); ++i) {
    if (q == '"' && text[i] == '\\') {
      ++i;
      continue;
    }
    if (text[i] != q) continue;
    if (q == '\'' && i + 1 < text.size() && text[i + 1] == '\'') {
      ++i;
      continue;
    }
    return true;
  }
  return false;
}

// every quoted scalar under @p node (yaml-cpp tags them "!") must end before the text does
void check_quotes(const YAML::Node& node, const std::string& text, const std::string& source) {
  if (node.IsScalar()) {
    const YAML::Mark m = node.Mark();
    if (node.Tag() == "!" && m.pos >= 0 && static_cast<std::size_t>(m.pos) < text.size() &&
        (text[static_cast<std::size_t>(m.pos)] == '"' || text[static_cast<std::size_t>(m.pos)] == '\'') &&
        !quote_closed(text, static_cast<std::size_t>(m.pos)))
      throw YamlError(where(source, m) + "malformed YAML: the quote " + std::string(1, text[static_cast<std::size_t>(m.pos)]) +
                      " opened here is never closed");
    return;
  }
  if (node.IsSequence())
    for (const YAML::Node& e : node) check_quotes(e, text, source);
  if (node.IsMap())
    for (const auto& kv : node) {
      check_quotes(kv.first, text, source);
      check_quotes(kv.second, text, source);
    }
}

}  // namespace

YAML::Node load_yaml_document(const std::string& text, const std::string& source) {
  std::vector<YAML::Node> docs;
  try {
    docs = YAML::LoadAll(text);
  } catch (const YAML::Exception& e) {
    throw YamlError(where(source, e.mark) + "malformed YAML: " + e.msg);
  }
  if (docs.empty()) return YAML::Node();
  if (docs.size() > 1)
    throw YamlError(where(source, docs[1].Mark()) + "a second YAML document (after '---'); a config file holds one");
  check_quotes(docs[0], text, source);
  return docs[0];
}

}  // namespace kf::io
