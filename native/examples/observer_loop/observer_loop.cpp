// The observer in a C++ loop, as a 1 kHz controller calls it: one update per sample, no
// allocation, no Python. Replays a log so the result can be checked against the Python API.
//
//   observer_loop MODEL LOG OUT [K]
//     MODEL  a URDF (*.urdf, every joint free) or a serialized Pinocchio model (any other
//            name: `PinocchioModel.model.saveToString()`, with locked joints, armature and
//            payloads)
//     LOG    CSV with a header line: t, q_1..q_n, qd_1..qd_n, tau_1..tau_n [s, rad, rad/s, N·m];
//            tau of row k is the torque applied from t_k to t_{k+1}
//     OUT    CSV written: t, r_1..r_n [s, N·m]
//     K      observer gain [1/s] on every joint (default 50)
// Prints one JSON line: samples, joints and the time per update (median, 99th percentile,
// maximum) [µs].
#include <sensorless/sensorless.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

std::vector<std::vector<double>> read_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<double> row;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) row.push_back(std::stod(cell));
    rows.push_back(std::move(row));
  }
  return rows;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4 || argc > 5) {
    std::cerr << "usage: observer_loop MODEL LOG OUT [K]\n";
    return 2;
  }
  try {
    const std::string model_path = argv[1];
    sensorless::ArmDynamics arm = [&] {
      if (ends_with(model_path, ".urdf")) return sensorless::ArmDynamics::from_urdf(model_path);
      std::ifstream in(model_path);
      if (!in) throw std::runtime_error("cannot read " + model_path);
      std::stringstream text;
      text << in.rdbuf();
      return sensorless::ArmDynamics::from_serialized(text.str());
    }();
    const std::size_t n = arm.n();
    const double gain = argc == 5 ? std::stod(argv[4]) : 50.0;
    const auto rows = read_csv(argv[2]);
    if (rows.empty()) throw std::runtime_error("the log has no samples");
    for (const auto& row : rows)
      if (row.size() != 1 + 3 * n)
        throw std::runtime_error("each log row needs 1 + 3·" + std::to_string(n) + " columns");

    sensorless::MomentumObserver observer(arm, std::vector<double>(n, gain));
    std::vector<double> out(rows.size() * n, 0.0);
    std::vector<double> micros;
    micros.reserve(rows.size());
    observer.reset(rows[0][0], &rows[0][1], &rows[0][1 + n]);
    for (std::size_t k = 1; k < rows.size(); ++k) {  // the control loop
      const auto& row = rows[k];
      const auto start = std::chrono::steady_clock::now();
      const double* r = observer.update(row[0], &row[1], &row[1 + n], &rows[k - 1][1 + 2 * n]);
      const auto stop = std::chrono::steady_clock::now();
      std::copy(r, r + n, out.begin() + static_cast<std::ptrdiff_t>(k * n));
      micros.push_back(std::chrono::duration<double, std::micro>(stop - start).count());
    }

    std::ofstream csv(argv[3]);
    csv << "t";
    for (std::size_t i = 1; i <= n; ++i) csv << ",r_" << i;
    csv << "\n";
    char buf[32];
    for (std::size_t k = 0; k < rows.size(); ++k) {
      std::snprintf(buf, sizeof buf, "%.17g", rows[k][0]);
      csv << buf;
      for (std::size_t i = 0; i < n; ++i) {
        std::snprintf(buf, sizeof buf, ",%.17g", out[k * n + i]);
        csv << buf;
      }
      csv << "\n";
    }
    if (!csv) throw std::runtime_error(std::string("cannot write ") + argv[3]);

    std::vector<double> sorted = micros;
    std::sort(sorted.begin(), sorted.end());
    auto pct = [&](double f) { return sorted.empty() ? 0.0 : sorted[static_cast<std::size_t>(f * (sorted.size() - 1))]; };
    std::printf("{\"samples\": %zu, \"joints\": %zu, \"update_us_median\": %.4f, "
                "\"update_us_p99\": %.4f, \"update_us_max\": %.4f}\n",
                rows.size(), n, pct(0.5), pct(0.99), sorted.empty() ? 0.0 : sorted.back());
  } catch (const std::exception& e) {
    std::cerr << "observer_loop: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
