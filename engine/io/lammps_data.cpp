// The strict reader and the writer of LAMMPS atom_style sphere data files (lammps_data.hpp).
#include "engine/io/lammps_data.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include "engine/input_error.hpp"

namespace ss {

void LammpsSphereData::resize(size_t n) {
  id.resize(n);
  type.resize(n);
  for (auto* v : {&diameter, &density, &x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz}) v->resize(n);
  for (auto* v : {&ix, &iy, &iz}) v->resize(n);
}

namespace {

constexpr const char* kAtomsFormat = "atom_style sphere: id type diameter density x y z [ix iy iz]";
constexpr const char* kVelocitiesFormat = "id vx vy vz wx wy wz";
// Atoms may sit this fraction of the box length outside it (rounding in other writers).
constexpr double kBoxTolerance = 1e-6;
constexpr size_t kMaxTokens = 12;  // more than any line we accept; the rest are only counted

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

// A token as it may appear in a message: quoted, non-printable bytes escaped, cut short.
std::string quote(std::string_view s) {
  std::string out = "\"";
  size_t n = 0;
  for (unsigned char c : s) {
    if (++n > 40) {
      out += "...";
      break;
    }
    if (c >= 0x20 && c < 0x7f && c != '"') {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out + "\"";
}

std::optional<double> to_double(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);  // LAMMPS (atof) takes a '+'
  double v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<int64_t> to_int(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  int64_t v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) return std::nullopt;
  return v;
}

std::string num(double v) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

struct Line {
  size_t number = 0;
  std::string_view comment;  // text after '#', trimmed
  std::vector<std::string_view> tokens;
  size_t n_tokens = 0;  // may exceed tokens.size()
  bool blank() const { return n_tokens == 0; }
  // Section names and header keywords start with a letter; data lines never do.
  bool starts_with_word() const {
    if (blank()) return false;
    char c = tokens[0][0];
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z');
  }
  std::string joined(size_t from) const {
    std::string s;
    for (size_t i = from; i < tokens.size(); ++i)
      s += (s.empty() ? "" : " ") + std::string(tokens[i]);
    return s;
  }
};

// Problems with one atom's values, shared by the reader and check_lammps_data.
std::string atom_problem(const LammpsSphereData& d, size_t i) {
  if (d.id[i] <= 0) return "atom id must be a positive integer, got " + std::to_string(d.id[i]);
  const std::string who = "atom " + std::to_string(d.id[i]);
  if (d.type[i] < 1 || d.type[i] > d.n_atom_types)
    return who + " has type " + std::to_string(d.type[i]) + ", expected 1 to " +
           std::to_string(d.n_atom_types) + " (atom types in the header)";
  if (!(d.diameter[i] > 0) || !std::isfinite(d.diameter[i]))
    return who + " has diameter " + num(d.diameter[i]) + ", must be positive";
  if (!(d.density[i] > 0) || !std::isfinite(d.density[i]))
    return who + " has density " + num(d.density[i]) + ", must be positive (kg/m^3)";
  const double pos[3] = {d.x[i], d.y[i], d.z[i]};
  const double lo[3] = {d.box.xlo, d.box.ylo, d.box.zlo};
  const double hi[3] = {d.box.xhi, d.box.yhi, d.box.zhi};
  const char* axis[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(pos[k])) return who + " has non-finite " + axis[k];
    const double tol = kBoxTolerance * (hi[k] - lo[k]);
    if (pos[k] < lo[k] - tol || pos[k] > hi[k] + tol)
      return who + " at " + axis[k] + " = " + num(pos[k]) + " is outside the box [" + num(lo[k]) +
             ", " + num(hi[k]) + "] (" + axis[k] + "lo " + axis[k] + "hi)";
  }
  return {};
}

std::string box_problem(const LammpsBox& b) {
  const double lo[3] = {b.xlo, b.ylo, b.zlo};
  const double hi[3] = {b.xhi, b.yhi, b.zhi};
  const char* axis[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(lo[k]) || !std::isfinite(hi[k]) || !(lo[k] < hi[k]))
      return std::string(axis[k]) + "lo " + axis[k] + "hi must be finite with " + axis[k] +
             "lo < " + axis[k] + "hi, got " + num(lo[k]) + " " + num(hi[k]);
  return {};
}

class Parser {
 public:
  Parser(std::string_view text, std::string name) : text_(text), name_(std::move(name)) {}

  LammpsSphereData parse();

 private:
  [[noreturn]] void fail(size_t line, const std::string& message) const {
    throw InputError(name_ + ":" + std::to_string(line), message);
  }
  [[noreturn]] void fail_file(const std::string& message) const {
    throw InputError(name_, message);
  }

  // Next line split into tokens; false at the end of the text.
  bool next(Line& line);
  // Next line that is not blank or only a comment.
  bool next_nonblank(Line& line) {
    while (next(line))
      if (!line.blank()) return true;
    return false;
  }

  void parse_header(Line& first_section);
  double number(const Line& l, size_t i, const char* what) const;
  int64_t integer(const Line& l, size_t i, const char* what) const;
  // Reads `count` entry lines of section `name`, calling f on each; returns the line after.
  template <class F>
  bool read_entries(const std::string& name, int64_t count, const char* unit, Line& line, F&& f);
  // A last line without its newline (a write cut short) is refused.
  void check_last_line_complete() const;
  // The header's box has all three extents.
  void check_box(const Line& line) const;
  // Each section from its title line (`line`) to the line after it; false at the end of text.
  bool read_atoms(Line& line);
  bool read_velocities(Line& line);
  bool read_masses(Line& line);

  std::string_view text_;
  std::string name_;
  size_t pos_ = 0;
  size_t line_no_ = 0;
  LammpsSphereData d_;
  int64_t n_atoms_ = -1;
  std::unordered_map<int64_t, size_t> index_;  // atom id -> position in d_
};

bool Parser::next(Line& line) {
  if (pos_ >= text_.size()) return false;
  size_t end = text_.find('\n', pos_);
  if (end == std::string_view::npos) end = text_.size();
  std::string_view raw = text_.substr(pos_, end - pos_);
  pos_ = end + 1;
  line.number = ++line_no_;
  line.comment = {};
  size_t hash = raw.find('#');
  if (hash != std::string_view::npos) {
    line.comment = trim(raw.substr(hash + 1));
    raw = raw.substr(0, hash);
  }
  line.tokens.clear();
  line.n_tokens = 0;
  size_t i = 0;
  while (i < raw.size()) {
    while (i < raw.size() && is_space(raw[i])) ++i;
    if (i == raw.size()) break;
    size_t j = i;
    while (j < raw.size() && !is_space(raw[j])) ++j;
    if (line.tokens.size() < kMaxTokens) line.tokens.push_back(raw.substr(i, j - i));
    ++line.n_tokens;
    i = j;
  }
  return true;
}

double Parser::number(const Line& l, size_t i, const char* what) const {
  auto v = to_double(l.tokens[i]);
  if (!v) fail(l.number, std::string(what) + " must be a finite number, got " + quote(l.tokens[i]));
  return *v;
}

int64_t Parser::integer(const Line& l, size_t i, const char* what) const {
  auto v = to_int(l.tokens[i]);
  if (!v) fail(l.number, std::string(what) + " must be an integer, got " + quote(l.tokens[i]));
  return *v;
}

void Parser::parse_header(Line& line) {
  bool have_types = false, have[3] = {false, false, false};
  bool have_tilt = false;
  while (next_nonblank(line)) {
    if (line.starts_with_word()) return;  // first section keyword
    size_t n_num = 0;
    while (n_num < line.tokens.size() &&
           !std::isalpha(static_cast<unsigned char>(line.tokens[n_num][0])))
      ++n_num;
    const std::string key = line.joined(n_num);
    auto expect = [&](size_t n) {
      if (n_num != n || line.n_tokens != line.tokens.size())
        fail(line.number, "header line \"" + key + "\" needs " + std::to_string(n) +
                              " number(s) before the keyword");
    };
    auto once = [&](bool& flag) {
      if (flag) fail(line.number, "header line \"" + key + "\" appears twice");
      flag = true;
    };
    if (key == "atoms") {
      expect(1);
      bool seen = n_atoms_ >= 0;
      once(seen);
      n_atoms_ = integer(line, 0, "atom count");
      if (n_atoms_ < 0 || n_atoms_ > kLammpsMaxAtoms)
        fail(line.number, "atom count must be in [0, " + std::to_string(kLammpsMaxAtoms) +
                              "], got " + std::to_string(n_atoms_));
    } else if (key == "atom types") {
      expect(1);
      once(have_types);
      int64_t n = integer(line, 0, "atom types");
      if (n < 1 || n > 1'000'000)
        fail(line.number, "atom types must be in [1, 1000000], got " + std::to_string(n));
      d_.n_atom_types = static_cast<int>(n);
    } else if (key == "xlo xhi" || key == "ylo yhi" || key == "zlo zhi") {
      expect(2);
      const int k = key[0] - 'x';
      once(have[k]);
      double lo = number(line, 0, (key.substr(0, 3)).c_str());
      double hi = number(line, 1, (key.substr(4, 3)).c_str());
      if (!(lo < hi)) fail(line.number, key + " must have lo < hi, got " + num(lo) + " " + num(hi));
      double* dst[3][2] = {
          {&d_.box.xlo, &d_.box.xhi}, {&d_.box.ylo, &d_.box.yhi}, {&d_.box.zlo, &d_.box.zhi}};
      *dst[k][0] = lo;
      *dst[k][1] = hi;
    } else if (key == "xy xz yz") {
      expect(3);
      once(have_tilt);
      for (size_t i = 0; i < 3; ++i)
        if (number(line, i, "tilt factor") != 0)
          fail(line.number, "tilted (triclinic) boxes are not supported: xy xz yz must be 0 0 0");
    } else if (key == "bonds" || key == "angles" || key == "dihedrals" || key == "impropers" ||
               key == "bond types" || key == "angle types" || key == "dihedral types" ||
               key == "improper types" || key == "ellipsoids" || key == "lines" ||
               key == "triangles" || key == "bodies") {
      expect(1);
      if (integer(line, 0, key.c_str()) != 0)
        fail(line.number, "header line \"" + key + "\" must be 0 for atom_style sphere");
    } else {
      fail(line.number, "unknown header line " + quote(key.empty() ? line.joined(0) : key) +
                            "; expected atoms, atom types, xlo xhi, ylo yhi, zlo zhi, xy xz yz");
    }
  }
  line.n_tokens = 0;  // end of file inside the header
}

template <class F>
bool Parser::read_entries(const std::string& name, int64_t count, const char* unit, Line& line,
                          F&& f) {
  for (int64_t k = 0; k < count; ++k) {
    if (!next_nonblank(line))
      fail(line.number, "file ends in the " + name + " section after " + std::to_string(k) +
                            " of " + std::to_string(count) + " " + unit + " (truncated file?)");
    if (line.starts_with_word())
      fail(line.number, name + " section ends at " + quote(line.joined(0)) + " after " +
                            std::to_string(k) + " of " + std::to_string(count) + " " + unit +
                            " given in the header");
    f(line);
  }
  if (!next_nonblank(line)) return false;
  if (!line.starts_with_word())
    fail(line.number, name + " section has more lines than the " + std::to_string(count) + " " +
                          unit + " given in the header");
  return true;
}

void Parser::check_last_line_complete() const {
  // A last line without its newline is what a write cut short leaves: "1.25" cut to "1.2"
  // or an Atoms line cut before its image flags would still parse, so refuse it.
  if (text_.back() == '\n') return;
  const size_t start = text_.rfind('\n') == std::string_view::npos ? 0 : text_.rfind('\n') + 1;
  std::string_view last = text_.substr(start);
  last = trim(last.substr(0, last.find('#')));
  if (!last.empty() && start > 0)
    fail(static_cast<size_t>(std::count(text_.begin(), text_.end(), '\n')) + 1,
         "last line does not end with a newline (truncated file?)");
}

void Parser::check_box(const Line& line) const {
  const char* keys[3] = {"xlo xhi", "ylo yhi", "zlo zhi"};
  const double* lo[3] = {&d_.box.xlo, &d_.box.ylo, &d_.box.zlo};
  const double* hi[3] = {&d_.box.xhi, &d_.box.yhi, &d_.box.zhi};
  for (int k = 0; k < 3; ++k)
    if (!(*lo[k] < *hi[k])) fail(line.number, std::string("header lacks \"") + keys[k] + "\"");
}

bool Parser::read_atoms(Line& line) {
  const size_t section_line = line.number;
  if (!line.comment.empty()) {
    std::string_view style = line.comment.substr(0, line.comment.find_first_of(" \t"));
    if (style != "sphere")
      fail(section_line, "Atoms section is for atom_style " + quote(style) +
                             "; this reader takes atom_style sphere only");
  }
  return read_entries("Atoms", n_atoms_, "atoms", line, [&](const Line& l) {
    if (l.n_tokens != 7 && l.n_tokens != 10)
      fail(l.number, "Atoms line has " + std::to_string(l.n_tokens) +
                         " values, expected 7 or 10 (" + kAtomsFormat + ")");
    const size_t i = d_.id.size();
    d_.id.push_back(integer(l, 0, "atom id"));
    int64_t t = integer(l, 1, "atom type");
    if (t < 1 || t > d_.n_atom_types)
      fail(l.number, "atom type " + std::to_string(t) + " is not in 1 to " +
                         std::to_string(d_.n_atom_types) + " (atom types in the header)");
    d_.type.push_back(static_cast<int>(t));
    d_.diameter.push_back(number(l, 2, "diameter"));
    d_.density.push_back(number(l, 3, "density"));
    d_.x.push_back(number(l, 4, "x"));
    d_.y.push_back(number(l, 5, "y"));
    d_.z.push_back(number(l, 6, "z"));
    int img[3] = {0, 0, 0};
    if (l.n_tokens == 10)
      for (int k = 0; k < 3; ++k) {
        int64_t v = integer(l, 7 + k, "image flag");
        if (v < INT32_MIN || v > INT32_MAX)
          fail(l.number, "image flag out of range: " + quote(l.tokens[7 + k]));
        img[k] = static_cast<int>(v);
      }
    d_.ix.push_back(img[0]);
    d_.iy.push_back(img[1]);
    d_.iz.push_back(img[2]);
    if (std::string p = atom_problem(d_, i); !p.empty()) fail(l.number, p);
    if (!index_.emplace(d_.id[i], i).second)
      fail(l.number, "duplicate atom id " + std::to_string(d_.id[i]));
  });
}

bool Parser::read_velocities(Line& line) {
  d_.resize(d_.id.size());
  std::unordered_set<int64_t> done;
  return read_entries("Velocities", n_atoms_, "atoms", line, [&](const Line& l) {
    if (l.n_tokens != 7)
      fail(l.number, "Velocities line has " + std::to_string(l.n_tokens) +
                         " values, expected 7 (" + kVelocitiesFormat + ")");
    int64_t id = integer(l, 0, "atom id");
    auto it = index_.find(id);
    if (it == index_.end())
      fail(l.number, "Velocities line for atom id " + std::to_string(id) +
                         ", which is not in the Atoms section");
    if (!done.insert(id).second)
      fail(l.number, "duplicate Velocities line for atom id " + std::to_string(id));
    const size_t i = it->second;
    const char* names[6] = {"vx", "vy", "vz", "wx", "wy", "wz"};
    std::vector<double>* dst[6] = {&d_.vx, &d_.vy, &d_.vz, &d_.wx, &d_.wy, &d_.wz};
    for (int k = 0; k < 6; ++k) (*dst[k])[i] = number(l, 1 + k, names[k]);
  });
}

bool Parser::read_masses(Line& line) {
  std::vector<bool> done(static_cast<size_t>(d_.n_atom_types) + 1, false);
  return read_entries("Masses", d_.n_atom_types, "atom types", line, [&](const Line& l) {
    if (l.n_tokens != 2)
      fail(l.number,
           "Masses line has " + std::to_string(l.n_tokens) + " values, expected 2 (type mass)");
    int64_t t = integer(l, 0, "atom type");
    if (t < 1 || t > d_.n_atom_types)
      fail(l.number, "Masses line for type " + std::to_string(t) + ", expected 1 to " +
                         std::to_string(d_.n_atom_types));
    if (done[static_cast<size_t>(t)])
      fail(l.number, "duplicate Masses line for type " + std::to_string(t));
    done[static_cast<size_t>(t)] = true;
    double m = number(l, 1, "mass");
    if (!(m > 0)) fail(l.number, "mass must be positive, got " + num(m));
  });
}

LammpsSphereData Parser::parse() {
  Line line;
  if (!next(line)) fail_file("file is empty (expected a title line and a header)");
  check_last_line_complete();
  d_.title = std::string(trim(text_.substr(0, std::min(text_.find('\n'), text_.size()))));
  parse_header(line);
  if (n_atoms_ < 0) fail(line.number, "header lacks \"N atoms\"");
  if (line.blank() && n_atoms_ > 0)
    fail(line.number, "file ends after the header: no Atoms section");
  check_box(line);
  // Bounded by the text's size, so a header claiming 1e8 atoms in a short file stays cheap.
  const size_t reserve = std::min<size_t>(static_cast<size_t>(n_atoms_), text_.size() / 14 + 1);
  for (auto* v : {&d_.diameter, &d_.density, &d_.x, &d_.y, &d_.z}) v->reserve(reserve);
  d_.id.reserve(reserve);
  d_.type.reserve(reserve);
  index_.reserve(reserve);

  bool seen_atoms = false, seen_velocities = false, seen_masses = false;
  bool more = !line.blank();
  while (more) {
    const std::string section = line.joined(0);
    const size_t section_line = line.number;
    if (line.n_tokens != line.tokens.size()) fail(line.number, "section name is too long");
    auto once = [&](bool& flag) {
      if (flag) fail(section_line, section + " section appears twice");
      flag = true;
    };
    if (section == "Atoms") {
      once(seen_atoms);
      more = read_atoms(line);
    } else if (section == "Velocities") {
      once(seen_velocities);
      if (!seen_atoms) fail(section_line, "Velocities section must come after the Atoms section");
      more = read_velocities(line);
    } else if (section == "Masses") {
      once(seen_masses);
      more = read_masses(line);
    } else {
      fail(section_line, "section " + quote(section) +
                             " is not supported; an atom_style sphere file has Atoms, "
                             "Velocities and Masses");
    }
  }
  if (!seen_atoms && n_atoms_ > 0)
    fail(line_no_, "no Atoms section, but the header gives " + std::to_string(n_atoms_) + " atoms");
  d_.resize(d_.id.size());
  return std::move(d_);
}

}  // namespace

LammpsSphereData parse_lammps_data(std::string_view text, const std::string& name) {
  return Parser(text, name).parse();
}

LammpsSphereData read_lammps_data(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw InputError(path, std::string("cannot open LAMMPS data file: ") + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError(path, "cannot read LAMMPS data file");
  return parse_lammps_data(ss.str(), path);
}

void check_lammps_data(const LammpsSphereData& d) {
  const size_t n = d.id.size();
  const std::pair<const char*, size_t> sizes[] = {{"type", d.type.size()},
                                                  {"diameter", d.diameter.size()},
                                                  {"density", d.density.size()},
                                                  {"x", d.x.size()},
                                                  {"y", d.y.size()},
                                                  {"z", d.z.size()},
                                                  {"ix", d.ix.size()},
                                                  {"iy", d.iy.size()},
                                                  {"iz", d.iz.size()},
                                                  {"vx", d.vx.size()},
                                                  {"vy", d.vy.size()},
                                                  {"vz", d.vz.size()},
                                                  {"wx", d.wx.size()},
                                                  {"wy", d.wy.size()},
                                                  {"wz", d.wz.size()}};
  for (auto [name, size] : sizes)
    if (size != n)
      throw InputError(
          std::string("data.") + name,
          "has " + std::to_string(size) + " entries, data.id has " + std::to_string(n));
  if (n > static_cast<size_t>(kLammpsMaxAtoms))
    throw InputError("data.id", "more than " + std::to_string(kLammpsMaxAtoms) + " atoms");
  if (d.n_atom_types < 1) throw InputError("data.n_atom_types", "must be at least 1");
  if (std::string p = box_problem(d.box); !p.empty()) throw InputError("data.box", p);
  std::unordered_set<int64_t> ids;
  ids.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const std::string at = "[" + std::to_string(i) + "]";
    if (std::string p = atom_problem(d, i); !p.empty()) throw InputError("data.atom" + at, p);
    if (!ids.insert(d.id[i]).second)
      throw InputError("data.id" + at, "duplicate atom id " + std::to_string(d.id[i]));
    for (double v : {d.vx[i], d.vy[i], d.vz[i], d.wx[i], d.wy[i], d.wz[i]})
      if (!std::isfinite(v)) throw InputError("data.velocity" + at, "must be finite");
  }
}

std::string format_lammps_data(const LammpsSphereData& d) {
  check_lammps_data(d);
  std::string title =
      d.title.empty() ? "spreadsense LAMMPS data (atom_style sphere, units si)" : d.title;
  std::replace_if(
      title.begin(), title.end(), [](char c) { return c == '\n' || c == '\r'; }, ' ');
  std::string out;
  out.reserve(200 + d.size() * 160);
  out += title + "\n\n";
  out += std::to_string(d.size()) + " atoms\n";
  out += std::to_string(d.n_atom_types) + " atom types\n\n";
  out += num(d.box.xlo) + " " + num(d.box.xhi) + " xlo xhi\n";
  out += num(d.box.ylo) + " " + num(d.box.yhi) + " ylo yhi\n";
  out += num(d.box.zlo) + " " + num(d.box.zhi) + " zlo zhi\n";
  out += "\nAtoms # sphere\n\n";
  for (size_t i = 0; i < d.size(); ++i) {
    out += std::to_string(d.id[i]) + " " + std::to_string(d.type[i]) + " " + num(d.diameter[i]) +
           " " + num(d.density[i]) + " " + num(d.x[i]) + " " + num(d.y[i]) + " " + num(d.z[i]) +
           " " + std::to_string(d.ix[i]) + " " + std::to_string(d.iy[i]) + " " +
           std::to_string(d.iz[i]) + "\n";
  }
  out += "\nVelocities\n\n";
  for (size_t i = 0; i < d.size(); ++i) {
    out += std::to_string(d.id[i]) + " " + num(d.vx[i]) + " " + num(d.vy[i]) + " " + num(d.vz[i]) +
           " " + num(d.wx[i]) + " " + num(d.wy[i]) + " " + num(d.wz[i]) + "\n";
  }
  return out;
}

void write_lammps_data(const std::string& path, const LammpsSphereData& data) {
  const std::string text = format_lammps_data(data);
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw std::runtime_error(tmp + ": cannot create: " + std::strerror(errno));
  bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  ok = (std::fflush(f) == 0) && ok;
  ok = (std::fclose(f) == 0) && ok;
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": cannot write LAMMPS data file: " + why);
  }
}

}  // namespace ss
