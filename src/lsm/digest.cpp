#include "lsm/digest.hpp"

#include <openssl/evp.h>

#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>

namespace lsm {

std::string state_digest(const State& cs) {
    // for_each_state_field takes a mutable State so the checkpoint reader can fill it; hashing
    // only reads.
    State& s = const_cast<State&>(cs);
    std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx(EVP_MD_CTX_new(), EVP_MD_CTX_free);
    if (!ctx || EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) != 1)
        throw std::runtime_error("SHA-256 unavailable");
    for_each_state_field(s, [&](const StateField& f) {
        const std::uint64_t len = f.bytes.size();
        EVP_DigestUpdate(ctx.get(), f.name.data(), f.name.size());
        EVP_DigestUpdate(ctx.get(), &len, sizeof len);
        if (len) EVP_DigestUpdate(ctx.get(), f.bytes.data(), f.bytes.size());
    });
    std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
    unsigned int mdlen = 0;
    EVP_DigestFinal_ex(ctx.get(), md.data(), &mdlen);
    static const char* hex = "0123456789abcdef";
    std::string out;
    for (unsigned int k = 0; k < mdlen; ++k) {
        out += hex[md[k] >> 4];
        out += hex[md[k] & 15];
    }
    return out;
}

}  // namespace lsm
