// aorl: self-optimizing adaptive-optics control with reinforcement learning — the command-line tool.
#include <cstdio>

int main() {
  std::puts("aorl");
  return 0;
}
