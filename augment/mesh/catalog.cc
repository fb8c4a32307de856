// Sweet Home 3D furniture catalogs (import.h: ListCatalog, ListCatalogs, CatalogPath): the
// Java .properties reader and the catalog entries it describes.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <map>
#include <sstream>

#include <Eigen/SVD>

#include "augment/mesh/import.h"
#include "augment/mesh/zip_reader.h"
#include "core/error.h"
#include "core/io.h"

namespace viewaug {

namespace fs = std::filesystem;

namespace {

// ---------------------------------------------------------------------------------------------
// Java .properties (ISO-8859-1 with \uXXXX escapes) -> UTF-8 key/value pairs.

void AppendUtf8(std::string* out, uint32_t cp) {
  if (cp < 0x80) {
    out->push_back(static_cast<char>(cp));
  } else if (cp < 0x800) {
    out->push_back(static_cast<char>(0xC0 | (cp >> 6)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else {
    out->push_back(static_cast<char>(0xE0 | (cp >> 12)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  }
}

std::string Unescape(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c == '\\' && i + 1 < s.size()) {
      const char e = s[++i];
      if (e == 'u') {
        uint32_t cp = 0;
        bool ok = i + 4 < s.size();
        for (size_t k = 1; k <= 4 && ok; ++k) {
          const char h = s[i + k];
          if (!std::isxdigit(static_cast<unsigned char>(h))) ok = false;
          else cp = cp * 16 + static_cast<uint32_t>(std::isdigit(static_cast<unsigned char>(h)) ? h - '0' : (std::tolower(h) - 'a' + 10));
        }
        if (ok) {
          AppendUtf8(&out, cp);
          i += 4;
        } else {
          out += 'u';
        }
      } else if (e == 't') out += '\t';
      else if (e == 'n') out += '\n';
      else if (e == 'r') out += '\r';
      else out += e;
    } else {
      AppendUtf8(&out, c);  // ISO-8859-1 byte = code point
    }
  }
  return out;
}

std::vector<std::pair<std::string, std::string>> ParseProperties(const std::string& text) {
  std::vector<std::pair<std::string, std::string>> out;
  std::vector<std::string> lines;
  std::string logical;
  std::istringstream in(text);
  std::string line;
  bool continuing = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    size_t start = line.find_first_not_of(" \t\f");
    std::string trimmed = start == std::string::npos ? std::string() : line.substr(start);
    if (!continuing && (trimmed.empty() || trimmed[0] == '#' || trimmed[0] == '!')) continue;
    // An odd number of trailing backslashes continues the line.
    size_t bs = 0;
    while (bs < trimmed.size() && trimmed[trimmed.size() - 1 - bs] == '\\') ++bs;
    const bool cont = bs % 2 == 1;
    if (cont) trimmed.pop_back();
    logical += trimmed;
    continuing = cont;
    if (continuing) continue;
    // Key ends at the first unescaped '=', ':' or whitespace.
    size_t k = 0;
    while (k < logical.size()) {
      if (logical[k] == '\\') { k += 2; continue; }
      if (logical[k] == '=' || logical[k] == ':' || logical[k] == ' ' || logical[k] == '\t') break;
      ++k;
    }
    std::string key = logical.substr(0, std::min(k, logical.size()));
    size_t v = std::min(k, logical.size());
    while (v < logical.size() && (logical[v] == ' ' || logical[v] == '\t')) ++v;
    if (v < logical.size() && (logical[v] == '=' || logical[v] == ':')) ++v;
    while (v < logical.size() && (logical[v] == ' ' || logical[v] == '\t')) ++v;
    out.emplace_back(Unescape(key), Unescape(logical.substr(v)));
    logical.clear();
  }
  return out;
}

float ParseFloatField(const std::string& value, const std::string& where) {
  try {
    size_t used = 0;
    const float f = std::stof(value, &used);
    if (used == 0 || !std::isfinite(f)) throw std::invalid_argument("");
    return f;
  } catch (const std::exception&) {
    throw InputError(Str(where, ": '", value, "' is not a number"));
  }
}

std::vector<CatalogEntry> ParseCatalog(const std::string& catalog, const std::string& zip_path,
                                       const std::string& text) {
  const std::string where = zip_path + ":PluginFurnitureCatalog.properties";
  std::map<int, std::map<std::string, std::string>> items;
  for (const auto& [key, value] : ParseProperties(text)) {
    const size_t hash = key.rfind('#');
    if (hash == std::string::npos) continue;
    const std::string field = key.substr(0, hash), num = key.substr(hash + 1);
    if (num.empty() || !std::all_of(num.begin(), num.end(), [](unsigned char c) { return std::isdigit(c); }))
      continue;
    // Digits only, so the one failure left is a number beyond int (std::stoi: out_of_range).
    const size_t first = std::min(num.find_first_not_of('0'), num.size());
    if (num.size() - first > 9)
      throw InputError(Str(where, ": key '", key.size() > 60 ? key.substr(0, 60) + "..." : key,
                           "': entry index out of range (at most 999999999)"));
    items[std::stoi(num)][field] = value;
  }
  std::vector<CatalogEntry> out;
  for (const auto& item : items) {
    // Not a structured binding: clang 14 (the fuzz build) cannot capture those in a lambda.
    const int index = item.first;
    const std::map<std::string, std::string>& f = item.second;
    auto get = [&](const char* name) {
      auto it = f.find(name);
      return it == f.end() ? std::string() : it->second;
    };
    CatalogEntry e;
    e.catalog = catalog;
    e.index = index;
    e.id = get("id");
    e.name = get("name");
    e.category = get("category");
    e.creator = get("creator");
    e.model = ZipReader::NormalizeName(get("model"));
    if (e.model.empty()) continue;  // not a piece of furniture with a model
    const size_t slash = e.model.find_last_of('/');
    const std::string parent = slash == std::string::npos ? std::string() : e.model.substr(0, slash);
    e.folder = parent.substr(parent.find_last_of('/') == std::string::npos ? 0 : parent.find_last_of('/') + 1);
    const std::string field_where = Str(where, ": entry #", index);
    if (!get("width").empty()) e.width_cm = ParseFloatField(get("width"), field_where + " width");
    if (!get("depth").empty()) e.depth_cm = ParseFloatField(get("depth"), field_where + " depth");
    if (!get("height").empty()) e.height_cm = ParseFloatField(get("height"), field_where + " height");
    const std::string rot = get("modelRotation");
    if (!rot.empty()) {
      std::istringstream rs(rot);
      Eigen::Matrix3f m;
      for (int i = 0; i < 9; ++i) {
        std::string tok;
        if (!(rs >> tok)) throw InputError(Str(field_where, " modelRotation: expected 9 numbers, got '", rot, "'"));
        m(i / 3, i % 3) = ParseFloatField(tok, field_where + " modelRotation");
      }
      // Catalog matrices are rounded to ~7 digits; re-orthonormalise so that Rotate's
      // contract holds exactly.
      Eigen::JacobiSVD<Eigen::Matrix3f> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
      Eigen::Matrix3f r = svd.matrixU() * svd.matrixV().transpose();
      if (r.determinant() < 0 || (r - m).cwiseAbs().maxCoeff() > 1e-2f)
        throw InputError(Str(field_where, " modelRotation '", rot, "' is not a rotation"));
      e.model_rotation = r;
    }
    out.push_back(std::move(e));
  }
  return out;
}

std::string CatalogName(const std::string& catalog) {
  return fs::path(catalog).extension() == ".sh3f" ? fs::path(catalog).stem().string() : catalog;
}

}  // namespace

std::string CatalogPath(const std::string& catalog, const std::string& sh3d_dir) {
  if (catalog.size() > 5 && catalog.substr(catalog.size() - 5) == ".sh3f") return catalog;
  return (fs::path(sh3d_dir) / (catalog + ".sh3f")).string();
}

std::vector<std::string> ListCatalogs(const std::string& sh3d_dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(sh3d_dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(sh3d_dir, ec)) {
    if (e.path().extension() == ".sh3f") out.push_back(e.path().stem().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<CatalogEntry> ListCatalogIn(const ZipReader& zip, const std::string& catalog) {
  const auto text = zip.Read("PluginFurnitureCatalog.properties");
  if (!text) throw InputError(Str(zip.path(), ": no PluginFurnitureCatalog.properties (not a Sweet Home 3D catalog)"));
  return ParseCatalog(catalog, zip.path(), *text);
}

std::vector<CatalogEntry> ListCatalog(const std::string& catalog, const std::string& sh3d_dir) {
  const std::string path = CatalogPath(catalog, sh3d_dir);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw InputError(Str(path, ": Sweet Home 3D catalog not found (is the sweethome3d-furniture package installed?)"));
  }
  ZipReader zip(path);
  return ListCatalogIn(zip, CatalogName(catalog));
}

}  // namespace viewaug
