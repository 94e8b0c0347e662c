// libFuzzer target for the scenario loader: any input must either load or be refused with a
// ScenarioError (file:line:column, key path). Anything else — another exception, a crash, a
// sanitizer report, a hang — is a bug; the input then goes to tests/data/fuzz_regressions/.
#include <cstddef>
#include <cstdint>
#include <string>

#include "scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    try {
        (void)lsm::io::load_scenario_text(text, "fuzz.yaml");
    } catch (const lsm::io::ScenarioError&) {
        // the promised outcome for bad input
    }
    return 0;
}
