#pragma once
// `corrode play`: the interactive demo in a GLFW window with Dear ImGui panels. With no display
// it falls back to rendering the scene headlessly to PNG frames.

namespace corrode {

int playCommand(int argc, char** argv);

}  // namespace corrode
