#include "lsm/digest.hpp"

#include <openssl/evp.h>

#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>

namespace lsm {

namespace {
std::string hex_of(const unsigned char* md, unsigned int len) {
    static const char* hex = "0123456789abcdef";
    std::string out;
    for (unsigned int k = 0; k < len; ++k) {
        out += hex[md[k] >> 4];
        out += hex[md[k] & 15];
    }
    return out;
}

struct Hasher {
    EVP_MD_CTX* ctx;
    void bytes(std::string_view name, const void* data, std::uint64_t len) {
        EVP_DigestUpdate(ctx, name.data(), name.size());
        EVP_DigestUpdate(ctx, &len, sizeof len);
        if (len) EVP_DigestUpdate(ctx, data, len);
    }
    template <class T>
    void scalar(std::string_view name, T& v) {
        bytes(name, &v, sizeof v);
    }
    template <class T>
    void array(std::string_view name, std::vector<T>& v) {
        bytes(name, v.data(), v.size() * sizeof(T));
    }
};
}  // namespace

std::string state_digest(const State& cs) {
    // for_each_state_field takes a mutable State so the checkpoint reader can fill it; hashing
    // only reads.
    State& s = const_cast<State&>(cs);
    std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx(EVP_MD_CTX_new(), EVP_MD_CTX_free);
    if (!ctx || EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) != 1)
        throw std::runtime_error("SHA-256 unavailable");
    for_each_state_field(s, Hasher{ctx.get()});
    std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
    unsigned int mdlen = 0;
    EVP_DigestFinal_ex(ctx.get(), md.data(), &mdlen);
    return hex_of(md.data(), mdlen);
}

std::string sha256_hex(std::string_view bytes) {
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned int len = 0;
    if (EVP_Digest(bytes.data(), bytes.size(), md, &len, EVP_sha256(), nullptr) != 1)
        throw std::runtime_error("SHA-256 unavailable");
    return hex_of(md, len);
}

}  // namespace lsm
