#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "engine/input_error.hpp"
#include "engine/io/lammps_data.hpp"
#include "engine/util/rng.hpp"

namespace ss {
namespace {

namespace fs = std::filesystem;

fs::path scratch_dir() {
  fs::path p =
      fs::temp_directory_path() /
      ("ss_lammps_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
       ::testing::UnitTest::GetInstance()->current_test_info()->name());
  fs::create_directories(p);
  return p;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

LammpsSphereData awkward_data(size_t n) {
  LammpsSphereData d;
  d.title = "round trip # with a hash in the title";
  d.n_atom_types = 3;
  d.box = {-1.0 / 3, 2e-3 + 1e-19, 0.1, 0.7, -5e-4, 1.0 / 7};
  d.resize(n);
  Rng rng = Rng::for_scene(42);
  for (size_t i = 0; i < n; ++i) {
    d.id[i] = static_cast<int64_t>(1000 + 7 * i);
    d.type[i] = static_cast<int>(1 + i % 3);
    d.diameter[i] = rng.uniform(5e-6, 6e-5);
    d.density[i] = 7900 + rng.uniform();
    d.x[i] = rng.uniform(d.box.xlo, d.box.xhi);
    d.y[i] = rng.uniform(d.box.ylo, d.box.yhi);
    d.z[i] = rng.uniform(d.box.zlo, d.box.zhi);
    d.ix[i] = static_cast<int>(i % 5) - 2;
    d.iy[i] = -static_cast<int>(i % 3);
    d.iz[i] = 1;
    d.vx[i] = rng.normal() * 1e-2;
    d.vy[i] = -0.0;
    d.vz[i] = 1e-300 * rng.uniform();
    d.wx[i] = rng.normal() * 1e3;
    d.wy[i] = std::numeric_limits<double>::denorm_min();
    d.wz[i] = std::nextafter(1.0, 2.0);
  }
  d.diameter[0] = 0.1;            // not exact in binary
  if (n > 1) d.x[1] = d.box.xhi;  // on the boundary
  return d;
}

void expect_bitwise_equal(const std::vector<double>& a, const std::vector<double>& b,
                          const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (size_t i = 0; i < a.size(); ++i)
    ASSERT_TRUE(same_bits(a[i], b[i])) << what << "[" << i << "]: " << a[i] << " vs " << b[i];
}

TEST(LammpsData, RoundTripIsBitwiseExact) {
  const LammpsSphereData d = awkward_data(257);
  const fs::path dir = scratch_dir();
  const std::string path = (dir / "state.data").string();
  write_lammps_data(path, d);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  const LammpsSphereData r = read_lammps_data(path);
  EXPECT_EQ(r.title, d.title);
  EXPECT_EQ(r.n_atom_types, d.n_atom_types);
  EXPECT_EQ(r.id, d.id);
  EXPECT_EQ(r.type, d.type);
  EXPECT_EQ(r.ix, d.ix);
  EXPECT_EQ(r.iy, d.iy);
  EXPECT_EQ(r.iz, d.iz);
  const double box_a[] = {d.box.xlo, d.box.xhi, d.box.ylo, d.box.yhi, d.box.zlo, d.box.zhi};
  const double box_b[] = {r.box.xlo, r.box.xhi, r.box.ylo, r.box.yhi, r.box.zlo, r.box.zhi};
  for (int k = 0; k < 6; ++k) EXPECT_TRUE(same_bits(box_a[k], box_b[k])) << k;
  expect_bitwise_equal(d.diameter, r.diameter, "diameter");
  expect_bitwise_equal(d.density, r.density, "density");
  expect_bitwise_equal(d.x, r.x, "x");
  expect_bitwise_equal(d.y, r.y, "y");
  expect_bitwise_equal(d.z, r.z, "z");
  expect_bitwise_equal(d.vx, r.vx, "vx");
  expect_bitwise_equal(d.vy, r.vy, "vy");
  expect_bitwise_equal(d.vz, r.vz, "vz");
  expect_bitwise_equal(d.wx, r.wx, "wx");
  expect_bitwise_equal(d.wy, r.wy, "wy");
  expect_bitwise_equal(d.wz, r.wz, "wz");
  // Writing what was read gives the same text: nothing is lost or reformatted.
  EXPECT_EQ(format_lammps_data(r), format_lammps_data(d));
  fs::remove_all(dir);
}

TEST(LammpsData, WrittenFileHasTheLayoutLammpsReads) {
  LammpsSphereData d = awkward_data(2);
  const std::string text = format_lammps_data(d);
  EXPECT_EQ(text.substr(0, text.find('\n')), d.title);
  EXPECT_NE(text.find("\n2 atoms\n3 atom types\n"), std::string::npos);
  EXPECT_NE(text.find(" xlo xhi\n"), std::string::npos);
  EXPECT_NE(text.find("\nAtoms # sphere\n\n1000 1 0.1 "), std::string::npos);
  EXPECT_NE(text.find("\nVelocities\n\n1000 "), std::string::npos);
}

const char* kHandWritten = R"(LAMMPS data file: two steel spheres   
# a comment line before the header

2 atoms   # count
1 atom types
0 1e-3 xlo xhi
0.0 5e-4 ylo yhi
-1e-4 2e-4 zlo zhi
0 0 0 xy xz yz

Masses

1 4.1e-12

Atoms # sphere

# id type diameter density x y z ix iy iz
7 1 2.0e-5 7900 1e-4 2e-4 3e-5 0 -1 2
3 1 1.8e-5 7.9e3 9.99e-4 0 -1e-4 1 0 0   # at a corner

Velocities

3 0.5 0 0 0 0 10
7 -1 2 3 4 5 6
)";

TEST(LammpsData, ParsesHandWrittenFileWithCommentsImagesAndVelocities) {
  const LammpsSphereData d = parse_lammps_data(kHandWritten, "hand.data");
  EXPECT_EQ(d.title, "LAMMPS data file: two steel spheres");
  ASSERT_EQ(d.size(), 2u);
  EXPECT_EQ(d.n_atom_types, 1);
  EXPECT_EQ(d.box.xlo, 0.0);
  EXPECT_EQ(d.box.xhi, 1e-3);
  EXPECT_EQ(d.box.yhi, 5e-4);
  EXPECT_EQ(d.box.zlo, -1e-4);
  EXPECT_EQ(d.box.zhi, 2e-4);
  EXPECT_EQ(d.id, (std::vector<int64_t>{7, 3}));
  EXPECT_EQ(d.type, (std::vector<int>{1, 1}));
  EXPECT_EQ(d.diameter, (std::vector<double>{2.0e-5, 1.8e-5}));
  EXPECT_EQ(d.density, (std::vector<double>{7900, 7900}));
  EXPECT_EQ(d.x, (std::vector<double>{1e-4, 9.99e-4}));
  EXPECT_EQ(d.y, (std::vector<double>{2e-4, 0}));
  EXPECT_EQ(d.z, (std::vector<double>{3e-5, -1e-4}));
  EXPECT_EQ(d.ix, (std::vector<int>{0, 1}));
  EXPECT_EQ(d.iy, (std::vector<int>{-1, 0}));
  EXPECT_EQ(d.iz, (std::vector<int>{2, 0}));
  // Velocities are listed in another order than the atoms: matched by id.
  EXPECT_EQ(d.vx, (std::vector<double>{-1, 0.5}));
  EXPECT_EQ(d.vy, (std::vector<double>{2, 0}));
  EXPECT_EQ(d.vz, (std::vector<double>{3, 0}));
  EXPECT_EQ(d.wx, (std::vector<double>{4, 0}));
  EXPECT_EQ(d.wy, (std::vector<double>{5, 0}));
  EXPECT_EQ(d.wz, (std::vector<double>{6, 10}));
}

TEST(LammpsData, ParsesFileWithoutVelocitiesOrImagesAndWithCrlf) {
  const std::string text =
      "title\r\n\r\n1 atoms\r\n2 atom types\r\n0 1 xlo xhi\r\n0 1 ylo yhi\r\n0 1 zlo zhi\r\n\r\n"
      "Atoms\r\n\r\n1 2 0.25 1000 0.5 0.5 +0.5\r\n";
  const LammpsSphereData d = parse_lammps_data(text, "crlf.data");
  EXPECT_EQ(d.title, "title");
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d.type[0], 2);
  EXPECT_EQ(d.diameter[0], 0.25);
  EXPECT_EQ(d.density[0], 1000.0);
  EXPECT_EQ(d.z[0], 0.5);
  EXPECT_EQ(d.ix[0], 0);
  EXPECT_EQ(d.iz[0], 0);
  for (const auto* v : {&d.vx, &d.vy, &d.vz, &d.wx, &d.wy, &d.wz}) EXPECT_EQ((*v)[0], 0.0);
}

TEST(LammpsData, AcceptsEmptySystem) {
  const LammpsSphereData d =
      parse_lammps_data("t\n0 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n", "e");
  EXPECT_EQ(d.size(), 0u);
}

// Header for the malformed catalogue: lines 1-8, so the first Atoms line is line 9.
const std::string kHead =
    "t\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\nAtoms # sphere\n\n";
const std::string kAtom1 = "1 1 0.1 7900 0.5 0.5 0.5\n";
const std::string kAtom2 = "2 1 0.1 7900 0.2 0.2 0.2\n";

struct Malformed {
  const char* name;
  std::string text;
  std::string field;    // "bad.data:<line>" or "bad.data"
  std::string message;  // a piece the message must contain
};

TEST(LammpsData, RefusesMalformedFilesNamingLineAndField) {
  const std::vector<Malformed> cases = {
      {"too few values", kHead + "1 1 0.1 7900 0.5\n" + kAtom2, "bad.data:9",
       "Atoms line has 5 values, expected 7 or 10 (atom_style sphere: id type diameter density x "
       "y z [ix iy iz])"},
      {"eight values", kHead + "1 1 0.1 7900 0.5 0.5 0.5 0\n" + kAtom2, "bad.data:9",
       "has 8 values"},
      {"fewer atoms than the header", kHead + kAtom1 + "\nVelocities\n\n1 0 0 0 0 0 0\n",
       "bad.data:11", "Atoms section ends at \"Velocities\" after 1 of 2 atoms"},
      {"more atoms than the header", kHead + kAtom1 + kAtom2 + "3 1 0.1 7900 0.3 0.3 0.3\n",
       "bad.data:11", "more lines than the 2 atoms"},
      {"duplicate id", kHead + kAtom1 + "1 1 0.1 7900 0.2 0.2 0.2\n", "bad.data:10",
       "duplicate atom id 1"},
      {"zero diameter", kHead + kAtom1 + "2 1 0 7900 0.2 0.2 0.2\n", "bad.data:10",
       "atom 2 has diameter 0, must be positive"},
      {"negative density", kHead + "1 1 0.1 -7900 0.5 0.5 0.5\n" + kAtom2, "bad.data:9",
       "density -7900"},
      {"nan coordinate", kHead + "1 1 0.1 7900 nan 0.5 0.5\n" + kAtom2, "bad.data:9",
       "x must be a finite number, got \"nan\""},
      {"overflowing number", kHead + "1 1 0.1 7900 0.5 1e400 0.5\n" + kAtom2, "bad.data:9",
       "y must be a finite number, got \"1e400\""},
      {"garbled number", kHead + "1 1 0.1.2 7900 0.5 0.5 0.5\n" + kAtom2, "bad.data:9",
       "diameter must be a finite number, got \"0.1.2\""},
      {"outside the box", kHead + kAtom1 + "2 1 0.1 7900 0.2 1.01 0.2\n", "bad.data:10",
       "atom 2 at y = 1.01 is outside the box [0, 1]"},
      {"type above atom types", kHead + kAtom1 + "2 3 0.1 7900 0.2 0.2 0.2\n", "bad.data:10",
       "atom type 3 is not in 1 to 1"},
      {"fractional image flag", kHead + "1 1 0.1 7900 0.5 0.5 0.5 0 0.5 0\n" + kAtom2, "bad.data:9",
       "image flag must be an integer, got \"0.5\""},
      {"velocity of unknown atom",
       kHead + kAtom1 + kAtom2 + "\nVelocities\n\n1 0 0 0 0 0 0\n7 0 0 0 0 0 0\n", "bad.data:15",
       "atom id 7, which is not in the Atoms section"},
      {"short velocity line", kHead + kAtom1 + kAtom2 + "\nVelocities\n\n1 0 0 0\n", "bad.data:14",
       "Velocities line has 4 values, expected 7 (id vx vy vz wx wy wz)"},
      {"velocities before atoms",
       "t\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\nVelocities\n\n",
       "bad.data:7", "Velocities section must come after the Atoms section"},
      {"tilted box",
       "t\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n0.1 0 0 xy xz yz\n",
       "bad.data:7", "tilted (triclinic) boxes are not supported"},
      {"missing z bounds",
       "t\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\nAtoms\n\n" + kAtom1 + kAtom2,
       "bad.data:6", "header lacks \"zlo zhi\""},
      {"inverted box", "t\n2 atoms\n1 atom types\n1 0 xlo xhi\n", "bad.data:4",
       "xlo xhi must have lo < hi, got 1 0"},
      {"missing atom count", "t\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\nAtoms\n\n",
       "bad.data:6", "header lacks \"N atoms\""},
      {"no Atoms section", "t\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n",
       "bad.data:6", "no Atoms section"},
      {"unknown header line", "t\n2 atoms\n5 widgets\n", "bad.data:3",
       "unknown header line \"widgets\""},
      {"bonds in a sphere file", "t\n2 atoms\n4 bonds\n", "bad.data:3",
       "\"bonds\" must be 0 for atom_style sphere"},
      {"other atom style",
       "t\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\nAtoms # atomic\n\n",
       "bad.data:7", "atom_style \"atomic\"; this reader takes atom_style sphere only"},
      {"unsupported section", kHead + kAtom1 + kAtom2 + "\nPair Coeffs\n\n1 1.0 1.0\n",
       "bad.data:12", "section \"Pair Coeffs\" is not supported"},
      {"unknown section", kHead + kAtom1 + kAtom2 + "\nFrobnicate\n", "bad.data:12",
       "section \"Frobnicate\" is not supported"},
      {"Atoms twice", kHead + kAtom1 + kAtom2 + "\nAtoms\n\n" + kAtom1 + kAtom2, "bad.data:12",
       "Atoms section appears twice"},
      {"bad Masses",
       "t\n2 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\nMasses\n\n1 -2\n",
       "bad.data:9", "mass must be positive, got -2"},
      {"negative id", kHead + "-1 1 0.1 7900 0.5 0.5 0.5\n" + kAtom2, "bad.data:9",
       "atom id must be a positive integer, got -1"},
      {"header count not a number", "t\nmany atoms\n", "bad.data:2", "header lacks \"N atoms\""},
      {"last line cut short", kHead + kAtom1 + "2 1 0.1 7900 0.2 0.2 0.", "bad.data:10",
       "last line does not end with a newline (truncated file?)"},
      {"empty file", "", "bad.data", "file is empty"},
      {"binary garbage",
       std::string("\x7f"
                   "ELF\0\x01\x02\n\0\0\xff\xfe\n",
                   13),
       "bad.data:2", "unknown header line"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    try {
      parse_lammps_data(c.text, "bad.data");
      ADD_FAILURE() << "accepted: " << c.name;
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), c.field) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.message), std::string::npos)
          << "message: " << e.what() << "\nexpected to contain: " << c.message;
    }
  }
  EXPECT_GE(cases.size(), 12u);
}

TEST(LammpsData, TruncatedFileIsRefusedAtEveryCut) {
  const std::string text = format_lammps_data(awkward_data(3));
  // The cut inside the Velocities section is reported as a truncation.
  const std::string cut = text.substr(0, text.rfind('\n', text.size() - 2) + 1);
  try {
    parse_lammps_data(cut, "cut.data");
    ADD_FAILURE() << "accepted a truncated file";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("file ends in the Velocities section after 2 of 3 atoms"),
              std::string::npos)
        << e.what();
  }
  // Every shorter prefix is refused with an InputError, except cuts exactly at the end of
  // the Atoms section (Velocities are optional): those give the same atoms, at rest.
  const LammpsSphereData full = parse_lammps_data(text, "cut.data");
  size_t accepted = 0;
  for (size_t n = 0; n < text.size(); ++n) {
    try {
      const LammpsSphereData d = parse_lammps_data(text.substr(0, n), "cut.data");
      ++accepted;
      EXPECT_LE(n, text.find("Velocities"));
      EXPECT_EQ(d.id, full.id);
      EXPECT_EQ(d.z, full.z);
      EXPECT_EQ(d.iz, full.iz);
    } catch (const InputError&) {
    }
  }
  EXPECT_LE(accepted, 2u);
}

TEST(LammpsData, EnormousAtomCountWithFewLinesIsRefused) {
  const std::string head =
      "t\n99999999 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n\nAtoms\n\n";
  try {
    parse_lammps_data(head + kAtom1 + kAtom2, "big.data");
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "big.data:11");
    EXPECT_NE(std::string(e.what()).find("after 2 of 99999999 atoms"), std::string::npos)
        << e.what();
  }
  try {
    parse_lammps_data("t\n1000000000000 atoms\n", "big.data");
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "big.data:2");
    EXPECT_NE(std::string(e.what()).find("atom count must be in [0, 100000000]"),
              std::string::npos);
  }
  EXPECT_THROW(parse_lammps_data("t\n99999999999999999999999 atoms\n", "big.data"), InputError);
}

TEST(LammpsData, RandomAndMutatedInputOnlyEverThrowsInputError) {
  const std::string valid = format_lammps_data(awkward_data(4));
  Rng rng = Rng::for_scene(7);
  const char alphabet[] = "0123456789 .-+eE#\nAtomsVelcixyz\t\r";
  for (int trial = 0; trial < 3000; ++trial) {
    std::string s = valid;
    const int edits = 1 + static_cast<int>(rng.below(4));
    for (int k = 0; k < edits; ++k) {
      const size_t at = rng.below(s.size());
      switch (rng.below(3)) {
        case 0:
          s[at] = alphabet[rng.below(sizeof alphabet - 1)];
          break;
        case 1:
          s.erase(at, 1 + rng.below(8));
          break;
        default:
          s.insert(at, 1, static_cast<char>(rng.below(256)));
      }
    }
    try {
      const LammpsSphereData d = parse_lammps_data(s, "fuzz.data");
      EXPECT_NO_THROW(check_lammps_data(d));  // whatever is accepted is consistent
    } catch (const InputError&) {
    }
  }
}

TEST(LammpsData, WriterRefusesBadDataAndLeavesTheOldFile) {
  const fs::path dir = scratch_dir();
  const std::string path = (dir / "state.data").string();
  write_lammps_data(path, awkward_data(2));
  std::ifstream in(path);
  std::stringstream before;
  before << in.rdbuf();

  LammpsSphereData bad = awkward_data(2);
  bad.diameter[1] = 0;
  try {
    write_lammps_data(path, bad);
    ADD_FAILURE() << "wrote a zero diameter";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "data.atom[1]");
    EXPECT_NE(std::string(e.what()).find("diameter 0"), std::string::npos);
  }
  LammpsSphereData ragged = awkward_data(2);
  ragged.vz.pop_back();
  EXPECT_THROW(write_lammps_data(path, ragged), InputError);
  LammpsSphereData dup = awkward_data(2);
  dup.id[1] = dup.id[0];
  EXPECT_THROW(write_lammps_data(path, dup), InputError);

  std::ifstream again(path);
  std::stringstream after;
  after << again.rdbuf();
  EXPECT_EQ(after.str(), before.str());
  EXPECT_THROW(write_lammps_data((dir / "no/such/dir/x.data").string(), awkward_data(1)),
               std::runtime_error);
  fs::remove_all(dir);
}

TEST(LammpsData, MissingFileNamesThePath) {
  try {
    read_lammps_data("/nonexistent/dir/state.data");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "/nonexistent/dir/state.data");
  }
}

}  // namespace
}  // namespace ss
