// The sampled time series of a run: one column per observable, appended after steps on the
// sampling cadence. It is part of what a checkpoint holds (a resumed run's series equals an
// uninterrupted run's).
#pragma once

#include <string>
#include <vector>

#include "lsm/stepper.hpp"

namespace lsm::io {

struct Series {
    static const std::vector<std::string>& columns();
    std::vector<std::vector<double>> data = std::vector<std::vector<double>>(columns().size());

    void append(const Simulation& sim);
    std::size_t size() const { return data.empty() ? 0 : data[0].size(); }
    const std::vector<double>& column(const std::string& name) const;
    std::string csv() const;
};

}  // namespace lsm::io
