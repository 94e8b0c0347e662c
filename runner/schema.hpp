// A small JSON Schema validator for YAML documents.
//
// The scenario schema (schemas/scenario.schema.json) is the contract for scenario files; this
// validator walks a yaml-cpp node tree against it and produces the resolved document (defaults
// filled in) as JSON. It implements only the subset of draft 2020-12 the schema uses, and it
// refuses (std::logic_error) a schema that uses any other assertion keyword, so a keyword added
// to the schema later can never be silently ignored.
//
// Supported: type (object, number, integer, string, boolean, array), properties, required,
// additionalProperties: false (the only allowed value), minimum, maximum, exclusiveMinimum,
// exclusiveMaximum, enum, pattern, minLength, maxLength, items, minItems, maxItems, anyOf,
// default. Annotations: title, description, examples, $schema, $id, $comment and any "x-*"
// keyword; "x-minimum-note", "x-maximum-note" and "x-pattern-note" are appended to the error
// messages of the bound or pattern they explain.
//
// YAML typing rules (YAML 1.2 core schema, stricter where YAML 1.1 habits would surprise):
// - A quoted or block scalar is a string. A plain scalar is null (~, null, empty), a boolean
//   (true/false in three spellings), a decimal number, or text.
// - "string" accepts any non-null scalar, plain or quoted: `name: 123` and `name: yes` are the
//   strings "123" and "yes".
// - "number" accepts plain decimal literals only (300, -1.5, 2e-3). Quoted numbers, hex/octal
//   (0x10, 0o17), .nan, .inf and literals that overflow a double (1e999) are refused: every
//   number must be finite.
// - "integer" accepts plain decimal digit strings only (64, -3, +7). 64.5, 64.0 and 1e3 are
//   refused: an integer is written as an integer.
// - "boolean" accepts true/false (True/TRUE/False/FALSE); yes/no/on/off are refused.
// - null (an empty value, ~ or null) is a type error everywhere.
// - Explicit tags (!!str, !!float, !custom) are refused; write the plain value instead.
// - Duplicate keys, non-scalar keys and unknown keys are errors; an unknown key gets a
//   "did you mean" suggestion when a known key at that level is within edit distance 2.
// - Nesting deeper than ValidatorLimits::max_depth, or more than max_nodes nodes after alias
//   expansion (guards against alias bombs and self-referencing aliases), is refused.
//
// Locations are 1-based line and byte column. Line 0 / column 0 means "no position applies"
// (the error concerns the whole source).
#pragma once

#include <cstddef>
#include <map>
#include <nlohmann/json_fwd.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace YAML {
class Node;
}

namespace lsm::io {

struct Location {
    std::string source;  // file path, display name, or "--set <override>"
    int line = 0;        // 1-based; 0 when no position applies
    int column = 0;      // 1-based, in bytes; 0 when no position applies
};

// "<source>:<line>:<column>: <key.path>: <message>"; the key path part is left out when empty.
// `text` with every control byte (below 0x20, and DEL) written as \xNN: messages echo values
// and names from the user, and a terminal must not receive their ESC or BEL, nor a NUL cut them.
std::string printable(std::string_view text);

std::string format_diagnostic(const Location& where, const std::string& key_path,
                              const std::string& message);

class ValidationError : public std::runtime_error {
  public:
    ValidationError(Location where_, std::string key_path_, std::string message_);
    Location where;
    std::string key_path;  // dotted, list items as [i]: "material.r_break.block", "sweeps[2]"
    std::string message;   // without location and key path
};

// A subtree spliced into the document from another source (a --set override). Errors inside it
// are reported against `source`; on the subtree's first line its columns are shifted by
// `column_offset` (the value's offset inside the override text). Nodes without a position
// (maps created to hold the override) are reported at `fallback`.
struct SplicedSubtree {
    const YAML::Node* node = nullptr;  // must outlive the resolve() call
    std::string source;
    int column_offset = 0;
    Location fallback;
};

// Errors gathered instead of thrown one at a time (SchemaValidator::resolve with `collect`):
// every wrong, unknown or missing key of every map, in document order. A key whose value is
// wrong is resolved to its default (or its section's defaults) so the walk goes on; when one
// has none, `complete` is false and the resolved document lacks that key.
struct ValidationErrors {
    std::vector<ValidationError> list;
    bool complete = true;
};

struct ValidatorLimits {
    int max_depth = 32;              // nesting levels below the root
    std::size_t max_nodes = 100000;  // nodes visited, counting each alias expansion
};

class SchemaValidator {
  public:
    // Checks that `schema` uses only supported keywords (std::logic_error otherwise). The
    // schema is referenced, not copied: it must outlive the validator.
    explicit SchemaValidator(const nlohmann::json& schema, ValidatorLimits limits = {});

    // Validates `document` (positions refer to `source`) and writes the resolved document to
    // `out`. If `locations` is given it receives, for every key path present in the input,
    // where its value was written ("" is the root). Throws ValidationError on the first error;
    // with `collect`, errors of keys and values are gathered there instead (errors of the
    // document's shape, which the pre-pass finds — depth, size, tags, duplicate keys — and a
    // root that is not a map are still thrown, alone).
    void resolve(const YAML::Node& document, const std::string& source,
                 const std::vector<SplicedSubtree>& spliced, nlohmann::json& out,
                 std::map<std::string, Location>* locations = nullptr,
                 ValidationErrors* collect = nullptr) const;

  private:
    const nlohmann::json* schema_;
    ValidatorLimits limits_;
};

// ---- helpers shared by the loader, the tests and the docs ----

// Levenshtein distance (bytes).
std::size_t edit_distance(std::string_view a, std::string_view b);

// Length of the UTF-8 sequence starting at s[i], or 0 if it is not valid UTF-8.
std::size_t utf8_sequence(const std::string& s, std::size_t i);

// The candidate nearest to `given` if it is close enough to be a plausible typo (distance <= 2,
// and less than the length of `given`); "" otherwise. Ties go to the earlier candidate.
std::string nearest_name(std::string_view given, const std::vector<std::string>& candidates);

// The property names of an object schema, in the schema's (sorted) order.
std::vector<std::string> property_names(const nlohmann::json& object_schema);

// "unknown key 'mux'; did you mean 'mu'?", "unknown key 'mu' here; did you mean 'material.mu'?"
// or "unknown key 'x'; known keys here: a, b", for `key` met in a map described by
// `object_schema` (a part of `root_schema`).
std::string unknown_key_message(const nlohmann::json& root_schema,
                                const nlohmann::json& object_schema, const std::string& key);

// The sub-schema at a dotted key path ("material.r_break.block"), or nullptr.
const nlohmann::json* schema_at(const nlohmann::json& schema, std::string_view dotted_path);

// Dotted paths of every leaf (a property whose schema is not of type object).
std::vector<std::string> schema_leaf_paths(const nlohmann::json& schema);

// Splits "a.b.c" into {"a", "b", "c"} (empty segments are kept, so callers can refuse them).
std::vector<std::string> split_key_path(std::string_view dotted);

// Shortest text that reads back as the same double ("0.1", "300", "1e+09").
std::string format_number(double value);

}  // namespace lsm::io
