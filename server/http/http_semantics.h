// The parts of HTTP semantics the API's downloads share: byte ranges (RFC 9110 §14), entity tags
// and If-None-Match (§8.8.3, §13.1.2), content coding negotiation (Accept-Encoding, §12.5.3) and
// the Repr-Digest field (RFC 9530).
//
// Ranges are served for one range at a time: a Range of several ranges, of another unit or that
// does not parse is ignored and the whole representation sent, as §14.2 allows ("a server MAY
// ignore the Range header field"); only a well-formed single range that lies wholly past the
// end is unsatisfiable (416).
//
// Thread safety: pure functions.
#ifndef NEEDLERL_SERVER_HTTP_SEMANTICS_H_
#define NEEDLERL_SERVER_HTTP_SEMANTICS_H_

#include <cstdint>
#include <string>
#include <string_view>

namespace needlerl::server {

// What a Range field asks of a representation of `size` bytes.
struct RangeRequest {
  enum Kind {
    kWhole,          // no Range, or one that is ignored: 200 with everything
    kPartial,        // 206 with bytes [first, last]
    kUnsatisfiable,  // 416
  };
  Kind kind = kWhole;
  uint64_t first = 0, last = 0;  // inclusive; for kPartial, last < size
};

// The value of a Range field ("" when there is none) against a representation of `size` bytes:
// "bytes=a-b" (b clamped to size - 1), "bytes=a-" and "bytes=-n" (the last n bytes, all of them
// when n >= size) are kPartial, or kUnsatisfiable when a >= size or n == 0 (or size == 0).
RangeRequest ParseRange(std::string_view header, uint64_t size);

// The Content-Range of an answer to `range`: "bytes first-last/size" for kPartial,
// "bytes */size" for kUnsatisfiable.
std::string ContentRange(const RangeRequest& range, uint64_t size);

// A strong entity tag, quotes included, for a representation whose content hash is `hex`.
std::string StrongETag(std::string_view hex);

// Whether an If-None-Match value names `etag` (a quoted strong tag): "*", or a list of entity
// tags one of which equals it by the weak comparison (a W/ prefix is ignored). A value that does
// not parse names nothing.
bool NoneMatch(std::string_view if_none_match, std::string_view etag);

// Whether an Accept-Encoding value accepts gzip: "gzip" (or "x-gzip") listed with a weight
// above 0, or not listed and "*" is with a weight above 0. Codings compare case-insensitively;
// "q=0" refuses. No field (`accept_encoding` empty) accepts nothing but identity, which is what
// the daemon then sends. A weight that does not parse counts as 1.
bool AcceptsGzip(std::string_view accept_encoding);

// The Repr-Digest field value for a SHA-256 given as 64 hex digits: "sha-256=:<base64>:", the
// base64 of the 32 raw bytes (RFC 9530 §3, an RFC 8941 byte sequence). Empty if `hex` is not one.
// It digests the whole representation, so a 206 carries the same value as the 200.
std::string ReprDigestSha256(std::string_view hex);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_SEMANTICS_H_
