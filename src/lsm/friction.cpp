#include "lsm/friction.hpp"

#include <stdexcept>
#include <string>

namespace lsm {
namespace {

// `none`: unbonded pairs repel but never rub; no solve, no heat.
class NoFriction final : public FrictionSolver {
public:
    FrictionMethod method() const override { return FrictionMethod::none; }
    void solve(const Model&, const std::vector<Contact>& contacts, const HalfStep&,
               FrictionPairs&, std::vector<double>& f) override {
        f.assign(contacts.size(), 0.0);
    }
};

}  // namespace

std::unique_ptr<FrictionSolver> make_friction_solver(FrictionMethod method) {
    switch (method) {
        case FrictionMethod::none: return std::make_unique<NoFriction>();
        default: break;
    }
    throw std::invalid_argument(std::string("friction method '") + to_string(method) +
                                "' is not available in this version (use 'none')");
}

}  // namespace lsm
