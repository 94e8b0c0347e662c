#include "schema.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <bitset>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <system_error>
#include <utility>

namespace lsm::io {

using nlohmann::json;

std::string printable(std::string_view text) {
    std::string out;
    out.reserve(text.size());
    for (const char ch : text) {
        const auto c = static_cast<unsigned char>(ch);
        if (c < 0x20 || c == 0x7f) {  // ESC, BEL, NUL ... from YAML escapes or file names
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\x%02x", c);
            out += buf;
        } else {
            out += ch;
        }
    }
    return out;
}

std::string format_diagnostic(const Location& where, const std::string& key_path,
                              const std::string& message) {
    std::string out =
        where.source + ":" + std::to_string(where.line) + ":" + std::to_string(where.column) + ": ";
    if (!key_path.empty()) out += key_path + ": ";
    return printable(out + message);
}

ValidationError::ValidationError(Location where_, std::string key_path_, std::string message_)
    : std::runtime_error(format_diagnostic(where_, key_path_, message_)),
      where(std::move(where_)),
      key_path(std::move(key_path_)),
      message(std::move(message_)) {}

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

std::size_t edit_distance(std::string_view a, std::string_view b) {
    // Two-row dynamic programme; names are short, so no need for anything cleverer.
    std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        cur[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t subst = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0u : 1u);
            cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, subst});
        }
        std::swap(prev, cur);
    }
    return prev[b.size()];
}

std::string nearest_name(std::string_view given, const std::vector<std::string>& candidates) {
    std::string best;
    std::size_t best_d = std::numeric_limits<std::size_t>::max();
    for (const auto& c : candidates) {
        const std::size_t d = edit_distance(given, c);
        if (d < best_d) {
            best_d = d;
            best = c;
        }
    }
    // A suggestion 3 edits away, or one that rewrites the whole word, is noise rather than help.
    if (best_d <= 2 && best_d < given.size()) return best;
    return {};
}

std::vector<std::string> property_names(const json& object_schema) {
    std::vector<std::string> names;
    auto it = object_schema.find("properties");
    if (it == object_schema.end()) return names;
    for (const auto& item : it->items()) names.push_back(item.key());
    return names;
}

std::vector<std::string> split_key_path(std::string_view dotted) {
    std::vector<std::string> parts;
    std::size_t start = 0;
    while (true) {
        const std::size_t dot = dotted.find('.', start);
        if (dot == std::string_view::npos) {
            parts.emplace_back(dotted.substr(start));
            return parts;
        }
        parts.emplace_back(dotted.substr(start, dot - start));
        start = dot + 1;
    }
}

const json* schema_at(const json& schema, std::string_view dotted_path) {
    const json* cur = &schema;
    if (dotted_path.empty()) return cur;
    for (const auto& part : split_key_path(dotted_path)) {
        auto props = cur->find("properties");
        if (props == cur->end()) return nullptr;
        auto it = props->find(part);
        if (it == props->end()) return nullptr;
        cur = &*it;
    }
    return cur;
}

// Length of the UTF-8 sequence starting at s[i], or 0 if it is not valid UTF-8 (overlong forms,
// surrogates and code points above U+10FFFF are invalid).
std::size_t utf8_sequence(const std::string& s, std::size_t i) {
    const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
    const unsigned char c = b(i);
    std::size_t n = 0;
    std::uint32_t cp = 0;
    if (c < 0x80u) return 1;
    if (c >= 0xC2u && c <= 0xDFu) {
        n = 2;
        cp = c & 0x1Fu;
    } else if (c >= 0xE0u && c <= 0xEFu) {
        n = 3;
        cp = c & 0x0Fu;
    } else if (c >= 0xF0u && c <= 0xF4u) {
        n = 4;
        cp = c & 0x07u;
    } else {
        return 0;
    }
    if (i + n > s.size()) return 0;
    for (std::size_t k = 1; k < n; ++k) {
        if ((b(i + k) & 0xC0u) != 0x80u) return 0;
        cp = (cp << 6) | (b(i + k) & 0x3Fu);
    }
    if ((n == 3 && cp < 0x800u) || (n == 4 && cp < 0x10000u) || cp > 0x10FFFFu ||
        (cp >= 0xD800u && cp <= 0xDFFFu))
        return 0;
    return n;
}

namespace {

bool is_object_schema(const json& s) {
    auto t = s.find("type");
    return t != s.end() && t->is_string() && *t == "object";
}

void collect_leaves(const json& s, const std::string& prefix, std::vector<std::string>& out) {
    auto props = s.find("properties");
    if (props == s.end()) return;
    for (const auto& item : props->items()) {
        const std::string path = prefix.empty() ? item.key() : prefix + "." + item.key();
        if (is_object_schema(item.value()))
            collect_leaves(item.value(), path, out);
        else
            out.push_back(path);
    }
}

}  // namespace

std::vector<std::string> schema_leaf_paths(const json& schema) {
    std::vector<std::string> out;
    collect_leaves(schema, "", out);
    return out;
}

namespace {

// Every property path (sections and leaves) whose last segment is `key`.
void find_named(const json& s, const std::string& prefix, const std::string& key,
                std::vector<std::string>& out) {
    auto props = s.find("properties");
    if (props == s.end()) return;
    for (const auto& item : props->items()) {
        const std::string path = prefix.empty() ? item.key() : prefix + "." + item.key();
        if (item.key() == key) out.push_back(path);
        find_named(item.value(), path, key, out);
    }
}

}  // namespace

std::string unknown_key_message(const json& root_schema, const json& object_schema,
                                const std::string& key) {
    const std::vector<std::string> names = property_names(object_schema);
    std::string msg = "unknown key '" + key + "'";
    const std::string near = nearest_name(key, names);
    if (!near.empty()) return msg + "; did you mean '" + near + "'?";
    // A right key at the wrong level ("mu" at the top instead of under "material").
    std::vector<std::string> elsewhere;
    find_named(root_schema, "", key, elsewhere);
    if (!elsewhere.empty()) return msg + " here; did you mean '" + elsewhere.front() + "'?";
    msg += "; known keys here:";
    for (std::size_t i = 0; i < names.size(); ++i) msg += (i ? ", " : " ") + names[i];
    return msg;
}

std::string format_number(double value) {
    char buf[64];
    auto res = std::to_chars(buf, buf + sizeof buf, value);
    return std::string(buf, res.ptr);
}

namespace {

// ---------------------------------------------------------------------------------------------
// "pattern": a small regular-expression subset, matched byte by byte. std::regex would do, but
// it recurses per character (a stack overflow on long input), is slow to compile, and GCC 12
// warns inside it (-Wmaybe-uninitialized) under -O2 with sanitizers. Supported: ^ and $ as
// anchors, literals, '.', escapes (\d \w \s and escaped punctuation), classes [a-z_.-] and
// [^...], and the quantifiers * + ? {n} {n,} {n,m}. No groups or alternation: a pattern that
// needs them is refused when the schema is loaded.
// ---------------------------------------------------------------------------------------------

struct PatternAtom {
    std::bitset<256> bytes;  // bytes this atom matches
    std::size_t min = 1;
    std::size_t max = 1;  // SIZE_MAX: unbounded
};

struct Pattern {
    bool anchored_start = false;
    bool anchored_end = false;
    std::vector<PatternAtom> atoms;
};

std::bitset<256> escape_class(char c) {
    std::bitset<256> b;
    auto range = [&](int lo, int hi) {
        for (int i = lo; i <= hi; ++i) b.set(static_cast<std::size_t>(i));
    };
    switch (c) {
        case 'd':
            range('0', '9');
            break;
        case 'w':
            range('0', '9');
            range('a', 'z');
            range('A', 'Z');
            b.set('_');
            break;
        case 's':
            for (char w : std::string(" \t\n\r\f\v")) b.set(static_cast<unsigned char>(w));
            break;
        default:
            if (std::isalnum(static_cast<unsigned char>(c)))
                throw std::invalid_argument(std::string("unsupported escape \\") + c);
            b.set(static_cast<unsigned char>(c));
    }
    return b;
}

[[noreturn]] void bad_pattern(const std::string& why, const std::string& p) {
    throw std::invalid_argument(why + " in " + p);
}

// The class starting after the '[' at p[i]; i is left after its ']'.
std::bitset<256> parse_class(const std::string& p, std::size_t& i) {
    std::bitset<256> bytes;
    bool negate = false;
    if (i < p.size() && p[i] == '^') {
        negate = true;
        ++i;
    }
    bool first = true;
    while (i < p.size() && (p[i] != ']' || first)) {
        first = false;
        const int lo = static_cast<unsigned char>(p[i]);
        if (p[i] == '\\') {
            if (i + 1 >= p.size()) bad_pattern("trailing backslash", p);
            bytes |= escape_class(p[i + 1]);
            i += 2;
            continue;
        }
        ++i;
        // "a-z" is a range; a '-' first or last in the class is a literal.
        if (i + 1 < p.size() && p[i] == '-' && p[i + 1] != ']') {
            const int hi = static_cast<unsigned char>(p[i + 1]);
            if (hi < lo) bad_pattern("reversed range", p);
            for (int k = lo; k <= hi; ++k) bytes.set(static_cast<std::size_t>(k));
            i += 2;
        } else {
            bytes.set(static_cast<std::size_t>(lo));
        }
    }
    if (i >= p.size()) bad_pattern("unterminated character class", p);
    ++i;  // ']'
    if (negate) bytes.flip();
    return bytes;
}

// The quantifier at p[i], if there is one, into a.min and a.max; i is left after it.
void parse_quantifier(const std::string& p, std::size_t& i, PatternAtom& a) {
    if (i >= p.size()) return;
    const char q = p[i];
    if (q == '*' || q == '+' || q == '?') {
        a.min = q == '+' ? 1 : 0;
        a.max = q == '?' ? 1 : std::numeric_limits<std::size_t>::max();
        ++i;
    } else if (q == '{') {
        const std::size_t close = p.find('}', i);
        if (close == std::string::npos) bad_pattern("unterminated {", p);
        const std::string body = p.substr(i + 1, close - i - 1);
        const std::size_t comma = body.find(',');
        auto num = [&](const std::string& t) {
            if (t.empty() ||
                !std::all_of(t.begin(), t.end(), [](char d) { return d >= '0' && d <= '9'; }))
                bad_pattern("bad {n,m}", p);
            return static_cast<std::size_t>(std::stoul(t));
        };
        if (comma == std::string::npos) {
            a.min = a.max = num(body);
        } else {
            a.min = num(body.substr(0, comma));
            const std::string hi = body.substr(comma + 1);
            a.max = hi.empty() ? std::numeric_limits<std::size_t>::max() : num(hi);
            if (a.max < a.min) bad_pattern("bad {n,m}", p);
        }
        i = close + 1;
    }
}

Pattern compile_pattern(const std::string& p) {
    Pattern out;
    std::size_t i = 0;
    if (i < p.size() && p[i] == '^') {
        out.anchored_start = true;
        ++i;
    }
    while (i < p.size()) {
        const char c = p[i];
        if (c == '$' && i + 1 == p.size()) {
            out.anchored_end = true;
            break;
        }
        PatternAtom a;
        if (c == '\\') {
            if (i + 1 >= p.size()) bad_pattern("trailing backslash", p);
            a.bytes = escape_class(p[i + 1]);
            i += 2;
        } else if (c == '.') {
            a.bytes.set();
            a.bytes.reset('\n');
            ++i;
        } else if (c == '[') {
            ++i;
            a.bytes = parse_class(p, i);
        } else if (std::string_view("()|*+?{}^$").find(c) != std::string_view::npos) {
            bad_pattern(std::string("unsupported or misplaced '") + c + "'", p);
        } else {
            a.bytes.set(static_cast<unsigned char>(c));
            ++i;
        }
        parse_quantifier(p, i, a);
        out.atoms.push_back(a);
    }
    return out;
}

bool match_here(const Pattern& p, std::size_t atom, const std::string& s, std::size_t pos) {
    if (atom == p.atoms.size()) return !p.anchored_end || pos == s.size();
    const PatternAtom& a = p.atoms[atom];
    // Greedy: take as many as possible, then give back one at a time. Without groups the
    // recursion depth is the number of atoms, not the length of the input.
    std::size_t n = 0;
    while (n < a.max && pos + n < s.size() && a.bytes.test(static_cast<unsigned char>(s[pos + n])))
        ++n;
    if (n < a.min) return false;
    for (std::size_t k = n + 1; k-- > a.min;)
        if (match_here(p, atom + 1, s, pos + k)) return true;
    return false;
}

// JSON Schema semantics: the pattern may match anywhere unless anchored.
bool pattern_search(const Pattern& p, const std::string& s) {
    for (std::size_t start = 0; start <= s.size(); ++start) {
        if (match_here(p, 0, s, start)) return true;
        if (p.anchored_start) break;
    }
    return false;
}

// ---------------------------------------------------------------------------------------------
// Schema self-check: refuse keywords we would otherwise silently ignore.
// ---------------------------------------------------------------------------------------------

const std::set<std::string, std::less<>>& known_keywords() {
    static const std::set<std::string, std::less<>> k = {
        // assertions implemented here
        "type", "properties", "required", "additionalProperties", "minimum", "maximum",
        "exclusiveMinimum", "exclusiveMaximum", "enum", "pattern", "minLength", "maxLength",
        "items", "minItems", "maxItems", "anyOf",
        // annotations
        "default", "title", "description", "examples", "$schema", "$id", "$comment"};
    return k;
}

void check_schema(const json& s, const std::string& where) {
    auto fail = [&](const std::string& why) {
        throw std::logic_error("scenario schema at '" + where + "': " + why);
    };
    if (!s.is_object()) fail("a schema must be an object");
    for (const auto& item : s.items()) {
        const std::string& k = item.key();
        if (k.rfind("x-", 0) == 0) continue;
        if (known_keywords().count(k) == 0)
            fail("keyword '" + k + "' is not implemented by runner/schema.cpp");
    }
    if (s.contains("type")) {
        static const std::set<std::string, std::less<>> types = {"object", "number",  "integer",
                                                                 "string", "boolean", "array"};
        if (!s["type"].is_string() || types.count(s["type"].get<std::string>()) == 0)
            fail("'type' must be one of object, number, integer, string, boolean, array");
    } else if (!s.contains("anyOf")) {
        fail("every schema needs a 'type' or an 'anyOf'");
    }
    if (is_object_schema(s)) {
        // Open objects would let typos through, which is exactly what the schema must prevent.
        auto ap = s.find("additionalProperties");
        if (ap == s.end() || !ap->is_boolean() || ap->get<bool>())
            fail("objects must set additionalProperties: false");
        if (s.contains("properties")) {
            if (!s["properties"].is_object()) fail("'properties' must be an object");
            for (const auto& item : s["properties"].items())
                check_schema(item.value(), where.empty() ? item.key() : where + "." + item.key());
        }
        if (s.contains("required")) {
            if (!s["required"].is_array()) fail("'required' must be a list");
            for (const auto& r : s["required"])
                if (!r.is_string() || !s.contains("properties") || !s["properties"].contains(r))
                    fail("'required' names a property that does not exist");
        }
    }
    if (s.contains("items")) check_schema(s["items"], where + "[]");
    if (s.contains("anyOf")) {
        if (!s["anyOf"].is_array() || s["anyOf"].empty()) fail("'anyOf' must be a non-empty list");
        for (const auto& alt : s["anyOf"]) check_schema(alt, where);
    }
    if (s.contains("enum") && (!s["enum"].is_array() || s["enum"].empty()))
        fail("'enum' must be a non-empty list");
    if (s.contains("pattern")) {
        if (!s["pattern"].is_string()) fail("'pattern' must be a string");
        try {
            (void)compile_pattern(s["pattern"].get<std::string>());
        } catch (const std::invalid_argument& e) {
            fail(std::string("'pattern': ") + e.what());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// YAML scalar typing
// ---------------------------------------------------------------------------------------------

enum class Plain {
    null,
    boolean,         // true/false in the YAML 1.2 core spellings
    yaml11_boolean,  // yes/no/on/off/y/n: booleans to YAML 1.1 readers, text to us
    integer,         // decimal digits with optional sign
    decimal,         // any other decimal literal: 1.5, .5, 1e3
    hex_or_octal,    // 0x1f, 0o17
    infinity,        // .inf, -.inf
    nan,             // .nan
    text
};

bool all_of(std::string_view s, bool (*pred)(char)) {
    return !s.empty() && std::all_of(s.begin(), s.end(), pred);
}
bool is_digit(char c) {
    return c >= '0' && c <= '9';
}
bool is_hex(char c) {
    return is_digit(c) || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}
bool is_oct(char c) {
    return c >= '0' && c <= '7';
}

std::string_view strip_sign(std::string_view s) {
    if (!s.empty() && (s[0] == '+' || s[0] == '-')) s.remove_prefix(1);
    return s;
}

bool is_decimal_literal(std::string_view s) {
    s = strip_sign(s);
    std::size_t i = 0, int_digits = 0, frac_digits = 0;
    while (i < s.size() && is_digit(s[i])) ++i, ++int_digits;
    if (i < s.size() && s[i] == '.') {
        ++i;
        while (i < s.size() && is_digit(s[i])) ++i, ++frac_digits;
    }
    if (int_digits + frac_digits == 0) return false;
    if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
        ++i;
        if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
        std::size_t exp_digits = 0;
        while (i < s.size() && is_digit(s[i])) ++i, ++exp_digits;
        if (exp_digits == 0) return false;
    }
    return i == s.size();
}

Plain classify_plain(std::string_view s) {
    static const std::set<std::string_view> nulls = {"", "~", "null", "Null", "NULL"};
    static const std::set<std::string_view> bools = {"true",  "True",  "TRUE",
                                                     "false", "False", "FALSE"};
    static const std::set<std::string_view> bools11 = {"y",  "Y",   "yes", "Yes", "YES", "n",
                                                       "N",  "no",  "No",  "NO",  "on",  "On",
                                                       "ON", "off", "Off", "OFF"};
    if (nulls.count(s)) return Plain::null;
    if (bools.count(s)) return Plain::boolean;
    if (bools11.count(s)) return Plain::yaml11_boolean;
    const std::string_view u = strip_sign(s);
    if (all_of(u, is_digit)) return Plain::integer;
    if (is_decimal_literal(s)) return Plain::decimal;
    if (u.size() > 2 && u[0] == '0' && u[1] == 'x' && all_of(u.substr(2), is_hex))
        return Plain::hex_or_octal;
    if (u.size() > 2 && u[0] == '0' && u[1] == 'o' && all_of(u.substr(2), is_oct))
        return Plain::hex_or_octal;
    if (u == ".inf" || u == ".Inf" || u == ".INF") return Plain::infinity;
    if (s == ".nan" || s == ".NaN" || s == ".NAN") return Plain::nan;
    return Plain::text;
}

// yaml-cpp marks quoted and block scalars with the non-specific tag "!" and plain ones with "?".
bool is_quoted(const YAML::Node& n) {
    return n.Tag() == "!";
}

// At most about 40 bytes of `s` for a message, cut at a UTF-8 character boundary so that the
// message stays valid UTF-8 (it may end up in a JSON summary).
std::string clip(const std::string& s) {
    std::string out;
    for (std::size_t i = 0; i < s.size(); ++i) {
        const auto c = static_cast<unsigned char>(s[i]);
        if (out.size() >= 40 && (c & 0xC0u) != 0x80u) return out + "...";
        if (c == '\n')
            out += "\\n";
        else
            out += s[i];
    }
    return out;
}

std::string quoted_text(const std::string& s) {
    return "'" + clip(s) + "'";
}

// What a node is, for "expected X, got Y" messages.
std::string describe_node(const YAML::Node& n) {
    if (n.IsMap()) return "a map";
    if (n.IsSequence()) return "a list";
    if (!n.IsScalar()) return "an empty value (null)";
    if (is_quoted(n)) return "the string \"" + clip(n.Scalar()) + "\"";
    switch (classify_plain(n.Scalar())) {
        case Plain::null:
            return "an empty value (null)";
        case Plain::boolean:
            return "the boolean " + n.Scalar();
        case Plain::integer:
        case Plain::decimal:
        case Plain::hex_or_octal:
        case Plain::infinity:
        case Plain::nan:
            return "the number " + clip(n.Scalar());
        case Plain::yaml11_boolean:
        case Plain::text:
            break;
    }
    return quoted_text(n.Scalar());
}

// The JSON type a node would naturally have; used to pick the relevant anyOf alternative.
std::string natural_type(const YAML::Node& n) {
    if (n.IsMap()) return "object";
    if (n.IsSequence()) return "array";
    if (!n.IsScalar()) return "null";
    if (is_quoted(n)) return "string";
    switch (classify_plain(n.Scalar())) {
        case Plain::null:
            return "null";
        case Plain::boolean:
            return "boolean";
        case Plain::integer:
            return "integer";
        case Plain::decimal:
        case Plain::hex_or_octal:
        case Plain::infinity:
        case Plain::nan:
            return "number";
        case Plain::yaml11_boolean:
        case Plain::text:
            break;
    }
    return "string";
}

bool is_null_node(const YAML::Node& n) {
    return n.IsNull() ||
           (n.IsScalar() && !is_quoted(n) && classify_plain(n.Scalar()) == Plain::null);
}

std::size_t utf8_length(const std::string& s) {
    std::size_t n = 0;
    for (char ch : s)
        if ((static_cast<unsigned char>(ch) & 0xC0u) != 0x80u) ++n;
    return n;
}

std::string join_path(const std::string& parent, const std::string& key) {
    return parent.empty() ? key : parent + "." + key;
}

std::string enum_list(const json& values) {
    std::string out;
    for (const auto& v : values)
        out += (out.empty() ? "" : ", ") + (v.is_string() ? v.get<std::string>() : v.dump());
    return out;
}

std::string describe_range(const json& s) {
    std::string out;
    auto bound = [&](const char* key, const char* op) {
        if (!s.contains(key)) return;
        out += (out.empty() ? " " : " and ") + std::string(op) + " " +
               format_number(s[key].get<double>());
    };
    bound("exclusiveMinimum", ">");
    bound("minimum", ">=");
    bound("exclusiveMaximum", "<");
    bound("maximum", "<=");
    return out;
}

// What a schema accepts, for "expected X" messages.
std::string describe_schema(const json& s) {
    if (s.contains("anyOf")) {
        std::string out;
        for (const auto& alt : s["anyOf"])
            out += (out.empty() ? "" : ", or ") + describe_schema(alt);
        return out;
    }
    const std::string t = s.value("type", "");
    if (s.contains("enum")) {
        if (s["enum"].size() == 1) return "\"" + enum_list(s["enum"]) + "\"";
        return "one of " + enum_list(s["enum"]);
    }
    if (t == "object") return "a map";
    if (t == "array") return "a list";
    if (t == "string") return "a string";
    if (t == "boolean") return "true or false";
    if (t == "integer") return "an integer" + describe_range(s);
    if (t == "number") return "a number" + describe_range(s);
    return "a value";
}

bool type_accepts(const std::string& schema_type, const std::string& natural) {
    if (schema_type == natural) return true;
    // 64.5 for an integer and 3 for a number both belong to the numeric alternative.
    return (schema_type == "number" && natural == "integer") ||
           (schema_type == "integer" && natural == "number");
}

bool json_matches_type(const json& v, const json& s) {
    const std::string t = s.value("type", "");
    if (t == "number") return v.is_number();
    if (t == "integer") return v.is_number_integer();
    if (t == "string") return v.is_string();
    if (t == "boolean") return v.is_boolean();
    if (t == "object") return v.is_object();
    if (t == "array") return v.is_array();
    return false;
}

// Schema defaults are written as JSON literals; 300 must still become the double 300.0 so that
// the resolved document (and its hash) does not depend on whether a value was defaulted.
json coerce_default(const json& v, const json& s) {
    if (s.contains("anyOf")) {
        for (const auto& alt : s["anyOf"])
            if (json_matches_type(v, alt)) return coerce_default(v, alt);
        return v;
    }
    const std::string t = s.value("type", "");
    if (t == "number" && v.is_number()) return json(v.get<double>());
    if (t == "integer" && v.is_number_integer()) return json(v.get<std::int64_t>());
    return v;
}

std::string yaml_tag_display(const std::string& tag) {
    const std::string core = "tag:yaml.org,2002:";
    if (tag.rfind(core, 0) == 0) return "!!" + tag.substr(core.size());
    return tag;
}

// ---------------------------------------------------------------------------------------------
// The walk
// ---------------------------------------------------------------------------------------------

struct Frame {
    const std::string* source = nullptr;
    int column_offset = 0;
    const Location* fallback = nullptr;  // for nodes without a position; null: the caller's
};

class Walker {
  public:
    Walker(const json& root, const ValidatorLimits& limits,
           const std::vector<SplicedSubtree>& spliced, std::map<std::string, Location>* locations,
           ValidationErrors* collect = nullptr)
        : root_(&root),
          limits_(limits),
          spliced_(spliced),
          locations_(locations),
          collect_(collect) {}

    // Pre-pass over the whole tree, schema or not: depth, size, tags, keys, duplicates.
    void check_shape(const YAML::Node& node, Frame frame, const std::string& path, int depth,
                     const Location& key_loc);

    json value(const YAML::Node& node, const json& schema, Frame frame, const std::string& path,
               const Location& key_loc);

  private:
    // Switches to the spliced subtree's frame when `node` is the root of one.
    bool enter(const YAML::Node& node, Frame& frame) const {
        for (const auto& s : spliced_) {
            if (s.node != nullptr && node.is(*s.node)) {
                frame = Frame{&s.source, s.column_offset, &s.fallback};
                return true;
            }
        }
        return false;
    }

    static Location locate(const YAML::Node& node, const Frame& frame, const Location& fallback) {
        const YAML::Mark m = node.Mark();
        if (m.is_null()) return frame.fallback != nullptr ? *frame.fallback : fallback;
        const int col = m.column + 1 + (m.line == 0 ? frame.column_offset : 0);
        return Location{*frame.source, m.line + 1, col};
    }

    // A value is reported where it starts; a map, a list or an empty value (whose mark points
    // at whatever follows it) is reported where its key is.
    static Location where_of(const YAML::Node& node, const Frame& frame, const Location& key_loc,
                             bool switched) {
        if (!switched && (node.IsMap() || node.IsSequence() || is_null_node(node))) return key_loc;
        return locate(node, frame, key_loc);
    }

    json object(const YAML::Node* node, const json& schema, Frame frame, const std::string& path,
                const Location& here);
    json typed(const YAML::Node& node, const json& schema, Frame frame, const std::string& path,
               const Location& here);
    bool collecting() const { return collect_ != nullptr && trying_ == 0; }
    // What a key whose value was refused resolves to while errors are collected: its default,
    // or its section's defaults; nothing (and the document incomplete) when it has none.
    void substitute(json& out, const std::string& key, const json& sub, Frame frame,
                    const std::string& path, const Location& here);
    json array(const YAML::Node& node, const json& schema, Frame frame, const std::string& path,
               const Location& here);
    static bool boolean(const YAML::Node& node, const std::string& path, const Location& here);
    static std::string string(const YAML::Node& node, const json& schema, const std::string& path,
                              const Location& here);
    static void check_enum(const json& value, const std::string& shown, const json& schema,
                           const std::string& path, const Location& here);
    json any_of(const YAML::Node& node, const json& schema, Frame frame, const std::string& path,
                const Location& here);
    double number(const YAML::Node& node, const json& schema, const std::string& path,
                  const Location& here) const;
    std::int64_t integer(const YAML::Node& node, const json& schema, const std::string& path,
                         const Location& here) const;
    void check_range(double v, const json& schema, const std::string& shown,
                     const std::string& path, const Location& here) const;

    const json* root_;
    const ValidatorLimits& limits_;
    const std::vector<SplicedSubtree>& spliced_;
    std::map<std::string, Location>* locations_;
    ValidationErrors* collect_;
    int trying_ = 0;  // inside anyOf alternatives: errors must be thrown, so the next is tried
    std::size_t visited_ = 0;
    Location top_loc_;  // the top-level entry check_shape is inside
    std::string top_path_;
};

void Walker::check_shape(const YAML::Node& node, Frame frame, const std::string& path, int depth,
                         const Location& key_loc) {
    const bool switched = enter(node, frame);
    const Location here = where_of(node, frame, key_loc, switched);
    if (depth == 1) {
        top_loc_ = here;
        top_path_ = path;
    }
    // An alias bomb explodes deep inside shared nodes whose positions say nothing; name the
    // top-level entry being expanded instead.
    if (++visited_ > limits_.max_nodes)
        throw ValidationError(depth >= 1 ? top_loc_ : here, depth >= 1 ? top_path_ : path,
                              "the document has more than " + std::to_string(limits_.max_nodes) +
                                  " nodes (counting every alias expansion); refused");
    if (depth > limits_.max_depth)
        throw ValidationError(
            here, path,
            "nesting is deeper than " + std::to_string(limits_.max_depth) + " levels; refused");
    const std::string tag = node.Tag();
    if (!tag.empty() && tag != "?" && tag != "!")
        throw ValidationError(here, path,
                              "explicit YAML tags such as '" + yaml_tag_display(tag) +
                                  "' are not supported; write the plain value");
    if (node.IsSequence()) {
        std::size_t i = 0;
        for (const auto& item : node) {
            const std::string p = path + "[" + std::to_string(i++) + "]";
            check_shape(item, frame, p, depth + 1, locate(item, frame, here));
        }
    } else if (node.IsMap()) {
        std::map<std::string, Location> seen;
        for (auto it = node.begin(); it != node.end(); ++it) {
            // Copies: yaml-cpp's it-> returns a temporary proxy, so a reference would dangle.
            const YAML::Node k = it->first;
            const YAML::Node v = it->second;
            const Location kl = locate(k, frame, here);
            if (!k.IsScalar() || is_null_node(k))
                throw ValidationError(kl, path,
                                      "keys must be plain names, got " + describe_node(k));
            const std::string p = join_path(path, k.Scalar());
            auto [pos, fresh] = seen.emplace(k.Scalar(), kl);
            if (!fresh)
                throw ValidationError(kl, p,
                                      "duplicate key '" + clip(k.Scalar()) + "' (first given at " +
                                          std::to_string(pos->second.line) + ":" +
                                          std::to_string(pos->second.column) + ")");
            check_shape(v, frame, p, depth + 1, kl);
        }
    }
}

json Walker::value(const YAML::Node& node, const json& schema, Frame frame, const std::string& path,
                   const Location& key_loc) {
    const bool switched = enter(node, frame);
    const Location here = where_of(node, frame, key_loc, switched);
    if (locations_ != nullptr) (*locations_)[path] = here;
    if (schema.contains("anyOf")) return any_of(node, schema, frame, path, here);
    return typed(node, schema, frame, path, here);
}

json Walker::any_of(const YAML::Node& node, const json& schema, Frame frame,
                    const std::string& path, const Location& here) {
    const std::string natural = natural_type(node);
    std::vector<ValidationError> failures;
    std::vector<const json*> failed_alts;
    for (const auto& alt : schema["anyOf"]) {
        try {
            ++trying_;
            json result = typed(node, alt, frame, path, here);
            --trying_;
            return result;
        } catch (const ValidationError& e) {
            --trying_;
            failures.push_back(e);
            failed_alts.push_back(&alt);
        }
    }
    const std::string expected = describe_schema(schema);
    // The error of the alternative the value was evidently meant for says the most.
    for (std::size_t i = 0; i < failures.size(); ++i) {
        if (type_accepts(failed_alts[i]->value("type", ""), natural))
            throw ValidationError(failures[i].where, failures[i].key_path,
                                  failures[i].message + "; allowed: " + expected);
    }
    throw ValidationError(here, path, "expected " + expected + ", got " + describe_node(node));
}

json Walker::typed(const YAML::Node& node, const json& schema, Frame frame, const std::string& path,
                   const Location& here) {
    const std::string type = schema.value("type", "");
    auto type_error = [&]() {
        const std::string what = path.empty() ? "the top level must be " + describe_schema(schema) +
                                                    " of keys such as 'name: ...'"
                                              : "expected " + describe_schema(schema);
        throw ValidationError(here, path, what + ", got " + describe_node(node));
    };
    if (is_null_node(node)) type_error();

    if (type == "object") {
        if (!node.IsMap()) type_error();
        return object(&node, schema, frame, path, here);
    }
    if (type == "array") {
        if (!node.IsSequence()) type_error();
        return array(node, schema, frame, path, here);
    }
    if (!node.IsScalar()) type_error();

    json result;
    if (type == "number")
        result = number(node, schema, path, here);
    else if (type == "integer")
        result = integer(node, schema, path, here);
    else if (type == "boolean")
        result = boolean(node, path, here);
    else if (type == "string")
        result = string(node, schema, path, here);
    else
        throw std::logic_error("scenario schema: unsupported type '" + type + "' at " + path);
    if (schema.contains("enum")) check_enum(result, node.Scalar(), schema, path, here);
    return result;
}

json Walker::array(const YAML::Node& node, const json& schema, Frame frame, const std::string& path,
                   const Location& here) {
    const std::size_t n = node.size();
    if (schema.contains("minItems") && n < schema["minItems"].get<std::size_t>())
        throw ValidationError(
            here, path,
            "needs at least " + schema["minItems"].dump() + " items, got " + std::to_string(n));
    if (schema.contains("maxItems") && n > schema["maxItems"].get<std::size_t>())
        throw ValidationError(
            here, path,
            "takes at most " + schema["maxItems"].dump() + " items, got " + std::to_string(n));
    json out = json::array();
    std::size_t i = 0;
    for (const auto& item : node) {
        const std::string p = path + "[" + std::to_string(i++) + "]";
        if (schema.contains("items"))
            out.push_back(value(item, schema["items"], frame, p, locate(item, frame, here)));
    }
    return out;
}

bool Walker::boolean(const YAML::Node& node, const std::string& path, const Location& here) {
    const Plain k = is_quoted(node) ? Plain::text : classify_plain(node.Scalar());
    if (k != Plain::boolean) {
        std::string msg = "expected true or false, got " + describe_node(node);
        if (k == Plain::yaml11_boolean) msg += " (YAML 1.1 words are not accepted)";
        throw ValidationError(here, path, msg);
    }
    const char c = node.Scalar()[0];
    return c == 't' || c == 'T';
}

std::string Walker::string(const YAML::Node& node, const json& schema, const std::string& path,
                           const Location& here) {
    const std::string& s = node.Scalar();
    // The file is valid UTF-8 (checked before parsing), but yaml-cpp 0.7 decodes the
    // escapes \_ and \N to the single bytes 0xA0 and 0x85, not to their UTF-8 forms
    // (the fuzzer found this: the resolved scenario could not be written as JSON).
    for (std::size_t i = 0; i < s.size();) {
        const std::size_t n = utf8_sequence(s, i);
        if (n == 0)
            throw ValidationError(here, path,
                                  "the string holds a byte that is not UTF-8 (the YAML "
                                  "library decodes the escapes \\_ and \\N to such "
                                  "bytes); write the character itself");
        i += n;
    }
    const std::size_t len = utf8_length(s);
    if (schema.contains("minLength") && len < schema["minLength"].get<std::size_t>())
        throw ValidationError(here, path,
                              len == 0 ? std::string("must not be empty")
                                       : "must be at least " + schema["minLength"].dump() +
                                             " characters long, got " + std::to_string(len));
    if (schema.contains("maxLength") && len > schema["maxLength"].get<std::size_t>())
        throw ValidationError(here, path,
                              "must be at most " + schema["maxLength"].dump() +
                                  " characters long, got " + std::to_string(len));
    if (schema.contains("pattern")) {
        const std::string pat = schema["pattern"].get<std::string>();
        if (!pattern_search(compile_pattern(pat), s)) {
            std::string msg = quoted_text(s) + " does not match the pattern " + pat;
            if (schema.contains("x-pattern-note"))
                msg += " (" + schema["x-pattern-note"].get<std::string>() + ")";
            throw ValidationError(here, path, msg);
        }
    }
    return s;
}

// `shown` is the value as written, for the message and the nearest-name suggestion.
void Walker::check_enum(const json& value, const std::string& shown, const json& schema,
                        const std::string& path, const Location& here) {
    const auto& values = schema["enum"];
    if (std::find(values.begin(), values.end(), value) != values.end()) return;
    std::string msg = quoted_text(shown) + " is not one of: " + enum_list(values);
    std::vector<std::string> names;
    for (const auto& v : values)
        if (v.is_string()) names.push_back(v.get<std::string>());
    const std::string near = nearest_name(shown, names);
    if (!near.empty()) msg += "; did you mean '" + near + "'?";
    throw ValidationError(here, path, msg);
}

json Walker::object(const YAML::Node* node, const json& schema, Frame frame,
                    const std::string& path, const Location& here) {
    json out = json::object();
    static const json kNoProperties = json::object();
    const json& props = schema.contains("properties") ? schema["properties"] : kNoProperties;
    std::set<std::string> present;
    if (node != nullptr) {
        for (auto it = node->begin(); it != node->end(); ++it) {
            const YAML::Node k = it->first;  // copies, as in check_shape
            const YAML::Node v = it->second;
            const std::string key = k.Scalar();
            const Location kl = locate(k, frame, here);
            const std::string p = join_path(path, key);
            auto sub = props.find(key);
            if (sub == props.end()) {
                ValidationError e(kl, p, unknown_key_message(*root_, schema, clip(key)));
                if (!collecting()) throw e;
                collect_->list.push_back(e);
                continue;
            }
            present.insert(key);
            if (!collecting()) {
                out[key] = value(v, *sub, frame, p, kl);
                continue;
            }
            try {
                out[key] = value(v, *sub, frame, p, kl);
            } catch (const ValidationError& e) {
                collect_->list.push_back(e);
                substitute(out, key, *sub, frame, p, here);
            }
        }
    }
    const json empty_required = json::array();
    const json& required = schema.contains("required") ? schema["required"] : empty_required;
    for (const auto& item : props.items()) {
        const std::string& key = item.key();
        if (present.count(key)) continue;
        const json& sub = item.value();
        const std::string p = join_path(path, key);
        if (std::find(required.begin(), required.end(), key) != required.end()) {
            ValidationError e(here, p, "missing required key '" + key + "'");
            if (!collecting()) throw e;
            collect_->list.push_back(e);
            collect_->complete = false;
            continue;
        }
        if (is_object_schema(sub))
            out[key] = object(nullptr, sub, frame, p, here);  // fill the section's defaults
        else if (sub.contains("default"))
            out[key] = coerce_default(sub["default"], sub);
    }
    return out;
}

void Walker::substitute(json& out, const std::string& key, const json& sub, Frame frame,
                        const std::string& path, const Location& here) {
    if (is_object_schema(sub)) {
        try {
            ++trying_;  // a section with required keys has no defaults to stand in
            out[key] = object(nullptr, sub, frame, path, here);
            --trying_;
        } catch (const ValidationError&) {
            --trying_;
            collect_->complete = false;
        }
    } else if (sub.contains("default")) {
        out[key] = coerce_default(sub["default"], sub);
    } else {
        collect_->complete = false;
    }
}

void Walker::check_range(double v, const json& schema, const std::string& shown,
                         const std::string& path, const Location& here) const {
    // x-minimum-note / x-maximum-note say why a bound is where it is.
    auto fail = [&](const char* op, const json& bound, const char* note) {
        std::string msg = std::string("must be ") + op + " " + format_number(bound.get<double>()) +
                          ", got " + clip(shown);
        if (schema.contains(note)) msg += " (" + schema[note].get<std::string>() + ")";
        throw ValidationError(here, path, msg);
    };
    if (schema.contains("minimum") && !(v >= schema["minimum"].get<double>()))
        fail(">=", schema["minimum"], "x-minimum-note");
    if (schema.contains("exclusiveMinimum") && !(v > schema["exclusiveMinimum"].get<double>()))
        fail(">", schema["exclusiveMinimum"], "x-minimum-note");
    if (schema.contains("maximum") && !(v <= schema["maximum"].get<double>()))
        fail("<=", schema["maximum"], "x-maximum-note");
    if (schema.contains("exclusiveMaximum") && !(v < schema["exclusiveMaximum"].get<double>()))
        fail("<", schema["exclusiveMaximum"], "x-maximum-note");
}

double Walker::number(const YAML::Node& node, const json& schema, const std::string& path,
                      const Location& here) const {
    const std::string& s = node.Scalar();
    if (is_quoted(node))
        throw ValidationError(
            here, path,
            "expected a number, got " + describe_node(node) + " (write numbers without quotes)");
    switch (classify_plain(s)) {
        case Plain::integer:
        case Plain::decimal:
            break;
        case Plain::infinity:
        case Plain::nan:
            throw ValidationError(here, path, "must be a finite number, got " + clip(s));
        case Plain::hex_or_octal:
            throw ValidationError(here, path, "numbers must be written in decimal, got " + clip(s));
        case Plain::null:
        case Plain::boolean:
        case Plain::yaml11_boolean:
        case Plain::text:
            throw ValidationError(here, path, "expected a number, got " + describe_node(node));
    }
    // from_chars is locale-independent (strtod is not) and refuses a leading '+'.
    const std::string_view digits =
        s[0] == '+' ? std::string_view(s).substr(1) : std::string_view(s);
    double v = 0.0;
    const auto res = std::from_chars(digits.data(), digits.data() + digits.size(), v);
    if (res.ec == std::errc::result_out_of_range || !std::isfinite(v))
        throw ValidationError(
            here, path,
            "must be a finite number: " + clip(s) + " is outside the range of a double");
    if (res.ec != std::errc() || res.ptr != digits.data() + digits.size())
        throw ValidationError(here, path, "expected a number, got " + describe_node(node));
    check_range(v, schema, s, path, here);
    return v;
}

std::int64_t Walker::integer(const YAML::Node& node, const json& schema, const std::string& path,
                             const Location& here) const {
    const std::string& s = node.Scalar();
    if (is_quoted(node))
        throw ValidationError(
            here, path,
            "expected an integer, got " + describe_node(node) + " (write numbers without quotes)");
    switch (classify_plain(s)) {
        case Plain::integer:
            break;
        case Plain::decimal:
        case Plain::infinity:
        case Plain::nan:
            throw ValidationError(here, path, "must be an integer (digits only), got " + clip(s));
        case Plain::hex_or_octal:
            throw ValidationError(here, path,
                                  "integers must be written in decimal, got " + clip(s));
        case Plain::null:
        case Plain::boolean:
        case Plain::yaml11_boolean:
        case Plain::text:
            throw ValidationError(here, path, "expected an integer, got " + describe_node(node));
    }
    const std::string_view digits =
        s[0] == '+' ? std::string_view(s).substr(1) : std::string_view(s);
    std::int64_t v = 0;
    const auto res = std::from_chars(digits.data(), digits.data() + digits.size(), v);
    if (res.ec == std::errc::result_out_of_range)
        throw ValidationError(here, path, "integer " + clip(s) + " is too large");
    if (res.ec != std::errc() || res.ptr != digits.data() + digits.size())
        throw ValidationError(here, path, "expected an integer, got " + describe_node(node));
    check_range(static_cast<double>(v), schema, s, path, here);
    return v;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// SchemaValidator
// ---------------------------------------------------------------------------------------------

SchemaValidator::SchemaValidator(const json& schema, ValidatorLimits limits)
    : schema_(&schema), limits_(limits) {
    check_schema(schema, "");
}

void SchemaValidator::resolve(const YAML::Node& document, const std::string& source,
                              const std::vector<SplicedSubtree>& spliced, json& out,
                              std::map<std::string, Location>* locations,
                              ValidationErrors* collect) const {
    Walker walker(*schema_, limits_, spliced, locations, collect);
    const Frame root{&source, 0, nullptr};
    const YAML::Mark m = document.Mark();
    const Location root_loc =
        m.is_null() ? Location{source, 0, 0} : Location{source, m.line + 1, m.column + 1};
    walker.check_shape(document, root, "", 0, root_loc);
    out = walker.value(document, *schema_, root, "", root_loc);
}

}  // namespace lsm::io
