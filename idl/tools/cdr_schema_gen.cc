// himm-cdr-schema: reads the himm IDL files and writes a C++ source holding the layout of
// every struct as tables (see himm/wire/cdr_check.h), so that a received sample can be
// checked byte by byte against its type before Fast CDR decodes it.
//
// It understands the subset of IDL the project uses (docs/protocol.md): nested modules,
// structs of primitive, string, struct, sequence<T[, N]> and fixed array T name[N] fields,
// line and block comments, preprocessor lines. Anything else is an error, so a new IDL construct
// cannot slip past the check unnoticed.
//
// Usage: himm-cdr-schema OUT.cc IDL_ROOT FILE.idl...   (FILE paths relative to IDL_ROOT)
// Exit codes: 0 written, 1 parse error, 2 usage or I/O error.

#include <cctype>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

struct Field {
  std::string name;
  std::string kind;  // CdrKind enumerator
  std::string type;  // struct name when kind is kStruct
  bool sequence = false;
  unsigned long bound = 0;  // 0 = unbounded
  unsigned long array = 0;  // T name[array]; 0 = not an array
};

struct Struct {
  std::string name;  // qualified: himm_msgs::msg::Pose
  std::vector<Field> fields;
};

class ParseError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

std::string StripComments(const std::string& text) {
  std::string out;
  for (size_t i = 0; i < text.size(); ++i) {
    if (text.compare(i, 2, "//") == 0 || (text[i] == '#' && (i == 0 || text[i - 1] == '\n'))) {
      while (i < text.size() && text[i] != '\n') ++i;
      out += '\n';
    } else if (text.compare(i, 2, "/*") == 0) {
      const size_t end = text.find("*/", i + 2);
      if (end == std::string::npos) throw ParseError("unterminated block comment");
      i = end + 1;
      out += ' ';
    } else {
      out += text[i];
    }
  }
  return out;
}

std::vector<std::string> Tokenize(const std::string& text) {
  std::vector<std::string> tokens;
  for (size_t i = 0; i < text.size();) {
    const char c = text[i];
    if (std::isspace(static_cast<unsigned char>(c)) != 0) {
      ++i;
    } else if (std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_') {
      size_t j = i;
      while (j < text.size() && (std::isalnum(static_cast<unsigned char>(text[j])) != 0 ||
                                 text[j] == '_' || text.compare(j, 2, "::") == 0)) {
        j += text.compare(j, 2, "::") == 0 ? 2 : 1;
      }
      tokens.push_back(text.substr(i, j - i));
      i = j;
    } else {
      tokens.emplace_back(1, c);
      ++i;
    }
  }
  return tokens;
}

const std::map<std::string, std::string>& Primitives() {
  static const std::map<std::string, std::string> kinds = {
      {"boolean", "kBool"}, {"int8", "kInt8"},     {"uint8", "kUint8"},  {"octet", "kUint8"},
      {"int32", "kInt32"},  {"uint32", "kUint32"}, {"int64", "kInt64"},  {"uint64", "kUint64"},
      {"float", "kFloat"},  {"double", "kDouble"}, {"string", "kString"}};
  return kinds;
}

class Parser {
 public:
  explicit Parser(std::vector<Struct>* out) : out_(out) {}

  void ParseFile(const std::string& text) {
    tokens_ = Tokenize(StripComments(text));
    pos_ = 0;
    modules_.clear();
    while (pos_ < tokens_.size()) Definition();
  }

 private:
  const std::string& Peek() const {
    static const std::string kEnd;
    return pos_ < tokens_.size() ? tokens_[pos_] : kEnd;
  }
  std::string Next() {
    if (pos_ >= tokens_.size()) throw ParseError("unexpected end of file");
    return tokens_[pos_++];
  }
  void Expect(const std::string& t) {
    const std::string got = Next();
    if (got != t) throw ParseError("expected '" + t + "', got '" + got + "'");
  }

  std::string Scope() const {
    std::string s;
    for (const auto& m : modules_) s += m + "::";
    return s;
  }

  void Definition() {
    const std::string word = Next();
    if (word == "module") {
      modules_.push_back(Next());
      Expect("{");
      while (Peek() != "}") Definition();
      Expect("}");
      Expect(";");
      modules_.pop_back();
    } else if (word == "struct") {
      StructBody(Scope() + Next());
    } else if (word == ";") {
      // stray semicolon between definitions
    } else {
      throw ParseError("unsupported IDL construct '" + word + "'");
    }
  }

  // Resolves a type name against the enclosing modules, innermost first.
  std::string Resolve(const std::string& name) const {
    for (size_t depth = modules_.size() + 1; depth-- > 0;) {
      std::string candidate;
      for (size_t i = 0; i < depth; ++i) candidate += modules_[i] + "::";
      candidate += name;
      for (const Struct& s : *out_) {
        if (s.name == candidate) return candidate;
      }
    }
    throw ParseError("unknown type '" + name + "'");
  }

  void ElementType(Field* f) {
    const std::string type = Next();
    if (auto it = Primitives().find(type); it != Primitives().end()) {
      f->kind = it->second;
    } else if (type == "sequence") {
      throw ParseError("nested sequences are not supported");
    } else {
      f->kind = "kStruct";
      f->type = Resolve(type);
    }
  }

  void StructBody(const std::string& name) {
    Struct s;
    s.name = name;
    Expect("{");
    while (Peek() != "}") {
      Field f;
      if (Peek() == "sequence") {
        Next();
        Expect("<");
        ElementType(&f);
        f.sequence = true;
        if (Peek() == ",") {
          Next();
          f.bound = std::stoul(Next());
        }
        Expect(">");
      } else {
        ElementType(&f);
      }
      f.name = Next();
      if (Peek() == "[") {
        if (f.sequence) throw ParseError("arrays of sequences are not supported");
        Next();
        f.array = std::stoul(Next());
        if (f.array == 0) throw ParseError("array '" + f.name + "' has no elements");
        Expect("]");
      }
      Expect(";");
      s.fields.push_back(std::move(f));
    }
    Expect("}");
    Expect(";");
    out_->push_back(std::move(s));
  }

  std::vector<Struct>* out_;
  std::vector<std::string> tokens_;
  size_t pos_ = 0;
  std::vector<std::string> modules_;
};

int IndexOf(const std::vector<Struct>& structs, const std::string& name) {
  for (size_t i = 0; i < structs.size(); ++i) {
    if (structs[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

std::string Emit(const std::vector<Struct>& structs, const std::vector<std::string>& headers) {
  std::ostringstream o;
  o << "// Generated by himm-cdr-schema from the himm IDL. Do not edit.\n"
    << "#include \"himm/wire/cdr_check.h\"\n\n";
  for (const auto& h : headers) o << "#include \"" << h << "\"\n";
  o << "\nnamespace himm::wire {\nnamespace {\n\nconstexpr CdrField kFields[] = {\n";
  for (const Struct& s : structs) {
    for (const Field& f : s.fields) {
      o << "    {\"" << f.name << "\", CdrKind::" << f.kind << ", "
        << (f.sequence ? "true" : "false") << ", " << f.bound << "u, "
        << (f.type.empty() ? -1 : IndexOf(structs, f.type)) << ", " << f.array << "u},\n";
    }
  }
  o << "};\n\nconstexpr CdrStruct kStructs[] = {\n";
  size_t first = 0;
  for (const Struct& s : structs) {
    o << "    {\"" << s.name << "\", " << first << "u, " << s.fields.size()
      << "u, sizeof(::" << s.name << ")},\n";
    first += s.fields.size();
  }
  o << "};\n\n}  // namespace\n\n"
    << "std::span<const CdrStruct> CdrStructs() { return kStructs; }\n"
    << "std::span<const CdrField> CdrFields() { return kFields; }\n\n"
    << "}  // namespace himm::wire\n";
  return o.str();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: himm-cdr-schema OUT.cc IDL_ROOT FILE.idl...\n");
    return 2;
  }
  std::vector<Struct> structs;
  std::vector<std::string> headers;
  Parser parser(&structs);
  for (int i = 3; i < argc; ++i) {
    const std::string rel = argv[i];
    std::ifstream in(std::string(argv[2]) + "/" + rel);
    if (!in) {
      std::fprintf(stderr, "himm-cdr-schema: cannot read %s/%s\n", argv[2], rel.c_str());
      return 2;
    }
    std::stringstream text;
    text << in.rdbuf();
    try {
      parser.ParseFile(text.str());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "himm-cdr-schema: %s: %s\n", rel.c_str(), e.what());
      return 1;
    }
    headers.push_back(rel.substr(0, rel.rfind('.')) + ".h");
  }
  const std::string tmp = std::string(argv[1]) + ".tmp";
  {
    std::ofstream out(tmp);
    out << Emit(structs, headers);
    if (!out) {
      std::fprintf(stderr, "himm-cdr-schema: cannot write %s\n", tmp.c_str());
      return 2;
    }
  }
  if (std::rename(tmp.c_str(), argv[1]) != 0) {
    std::fprintf(stderr, "himm-cdr-schema: cannot write %s\n", argv[1]);
    return 2;
  }
  return 0;
}
