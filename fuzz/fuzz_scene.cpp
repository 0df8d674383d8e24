// Scene files: every component of every subsystem (fullSceneSchema), and
// scenes with a base. A base resolves to a small stand-in (the media test
// scene and a 16^3 phantom actor) instead of the built-in scene it names:
// building the 2049^2 default terrain for every input would make the
// fuzzer measure scene generation, not the parser and the edits.
#include "fuzz_support.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/scene_file.h"
#include "nimbus/volumes/volume_actor.h"

namespace {

nimbus::Result<nimbus::Registry> standIn(const std::string& base) {
  if (base.rfind("builtin:", 0) != 0) return nimbus::Error("", "", "expected \"builtin:<name>\"");
  nimbus::Registry r = std::move(nimbus::makeMediaTestScene(nimbus::MediaTestCase::BoxInFrontOfMesh).registry);
  const nimbus::Entity e = r.create();
  r.emplace<nimbus::Name>(e, nimbus::Name{"phantom"});
  nimbus::VolumeActor a;
  a.grid = nimbus::makeSpherePhantom(16);
  a.transferFunction = std::make_shared<nimbus::TransferFunction>(*nimbus::transferFunctionPreset("grey-ramp"));
  r.emplace<nimbus::VolumeActor>(e, std::move(a));
  return r;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const nimbus::SceneSchema schema = [] {
    nimbus::fuzz::init();
    nimbus::SceneSchema s = nimbus::fullSceneSchema();
    s.setBaseResolver(standIn);
    return s;
  }();
  (void)nimbus::parseScene(nimbus::fuzz::asText(data, size), "fuzz.json", nimbus::fuzz::folder(), schema);
  return 0;
}
