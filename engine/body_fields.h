#pragma once
// A body's co-located fields: the grids besides the level set's phi that share its shape (or are
// empty). The split (World::separate crops them onto the pieces), the grid recycling
// (World::recycleGrids), the piece storage reserve, the memory estimate (estimateGridBytes) and
// the checkpoint (scene/checkpoint.cpp) iterate this one list: a new field is added here.

#include <array>

#include "world.h"

namespace corrode {

// Where a field sits in a checkpoint body record (the format is unchanged by the list).
enum class CheckpointSection : uint8_t {
    Grids,    // after the brick flags (format 1): a present flag, then the values
    Erosion,  // at the end of the erosion section (format 5): a present flag, then the values
};

struct BodyField {
    const char* name;        // in messages: "density", "acid", ...
    ScalarGrid& (*of)(Body&);
    // How a split shares it: an amount (a concentration whose sum over the cells is conserved) goes
    // cell by cell to the piece that owns the cell; any other value is copied into every piece.
    bool amount;
    bool optional;           // may be empty: the gas when it is not tracked, tau_c when uniform
    float lo, hi;            // the values a checkpoint accepts (finite, in [lo, hi])
    CheckpointSection section;

    ScalarGrid& in(Body& b) const { return of(b); }
    const ScalarGrid& in(const Body& b) const { return of(const_cast<Body&>(b)); }
};

// In checkpoint order within each section.
inline constexpr std::array<BodyField, 5> kBodyFields = {{
    {"density", [](Body& b) -> ScalarGrid& { return b.density; }, false, false, 0.0f, 1e30f,
     CheckpointSection::Grids},                                                         // kg/m^3
    {"acid", [](Body& b) -> ScalarGrid& { return b.chem.acid; }, true, false, 0.0f, 1e30f,
     CheckpointSection::Grids},                                                         // mol/m^3
    {"temperature", [](Body& b) -> ScalarGrid& { return b.chem.temperature; }, false, false, 1e-3f, 1e5f,
     CheckpointSection::Grids},                                                         // K
    {"gas", [](Body& b) -> ScalarGrid& { return b.chem.gas; }, true, true, 0.0f, 1e30f,
     CheckpointSection::Grids},                                                         // mol/m^3
    {"tau_c", [](Body& b) -> ScalarGrid& { return b.erosion.criticalShear; }, false, true, 0.0f, 1e9f,
     CheckpointSection::Erosion},                                                       // Pa
}};

// The field density is measured with (the split crops it with phi, PieceOptions::measure), and
// the one that only a solid with a critical_shear_map has.
inline constexpr size_t kDensityField = 0;
inline constexpr size_t kCriticalShearField = 4;

// Bytes per cell of a solid's grids for the memory estimate: phi and the normal speed, and each
// co-located field it has (the gas always, reserved for the chemistry; tau_c with a map only).
constexpr int64_t gridBytesPerCell(bool criticalShearMap) {
    int64_t n = 2;
    for (size_t f = 0; f < kBodyFields.size(); ++f) n += f == kCriticalShearField && !criticalShearMap ? 0 : 1;
    return n * int64_t(sizeof(float));
}

}  // namespace corrode
