// himmctl decompose TEXT: split an instruction into target object, relative objects and
// areas.

#include "command.h"
#include "format.h"

namespace himm::ctl {
namespace {

class DecomposeCommand final : public Command {
 public:
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "decompose", "Split an instruction into target object, relative objects and areas");
    app->add_option("TEXT", text_, "Instruction or question")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto d = (*client)->Decompose(text_, ctx.Call());
    if (!d.ok()) return ctx.Fail(d.status());
    return ctx.Print(DecompositionJson(*d), DecompositionText(*d));
  }

 private:
  std::string text_;
};

}  // namespace

std::unique_ptr<Command> MakeDecomposeCommand() { return std::make_unique<DecomposeCommand>(); }

}  // namespace himm::ctl
