#include "plugin/core/runtime_internal.h"

namespace mvr::detail {

Runtime& runtime() {
    static Runtime r;
    return r;
}

}  // namespace mvr::detail
