// The sampled time series of a run: one column per observable, appended after steps on the
// sampling cadence. It is part of what a checkpoint holds (a resumed run's series equals an
// uninterrupted run's). One table (series_columns) names every column, its unit and where its
// value comes from; the CSV and HDF5 writers, the checkpoint and the summary read it, and a test
// holds analysis/lsmio.py's COLUMNS to it.
#pragma once

#include <string>
#include <vector>

#include "grains.hpp"
#include "lsm/stepper.hpp"

namespace lsm::io {

struct SeriesColumn {
    const char* name;
    const char* unit;  // model units (docs/MODEL.md, "Units and interactions") and the equation the
                       // value comes from
    double (*value)(const Observables&, const Ledger&, const ContactMotion&);
};
const std::vector<SeriesColumn>& series_columns();

struct Series {
    static const std::vector<std::string>& columns();  // the names of series_columns()
    std::vector<std::vector<double>> data = std::vector<std::vector<double>>(columns().size());

    // `grains`: the grains' contact split so far (RunProgress::grains.motion).
    void append(const Simulation& sim, const ContactMotion& grains);
    std::size_t size() const { return data.empty() ? 0 : data[0].size(); }
    const std::vector<double>& column(const std::string& name) const;
    std::string csv() const;
};

// Time series as /timeseries/<column> 1-D float64 datasets (chunked, unlimited length, so
// tools can append), written atomically.
void write_series_h5(const std::string& path, const Series& series);

}  // namespace lsm::io
