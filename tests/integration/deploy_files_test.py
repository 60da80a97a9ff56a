#!/usr/bin/env python3
"""docker/compose.yaml cannot run here (no Docker engine), so this checks that it describes the
fleet scripts/fleet.sh starts: the same parts (redis, admin, replica-I, balancer), every xinsd
with fleet.sh's flags (and only flags xinsd knows), the replicas copying the admin's maps, the
balancer in front of every replica on the ports they listen on, and Redis private with a
password.

    deploy_files_test.py --xinsd build/bin/xinsd --repo .
"""
import argparse
import ipaddress
import json
import os
import re
import subprocess
import sys
import unittest

import yaml  # python3-yaml

ARGS = None


def function_body(script, name):
    """The body of a shell function, on its own line (`f() { ...; }`) or below it."""
    m = (re.search(r"(?m)^%s\(\) \{ (.*) \}$" % re.escape(name), script) or
         re.search(r"(?ms)^%s\(\) \{\n(.*?)^\}" % re.escape(name), script))
    if not m:
        raise AssertionError(f"no function {name} in scripts/fleet.sh")
    return m.group(1)


def flags(text):
    return set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]+", text))


def flag_value(argv, flag):
    return argv[argv.index(flag) + 1]


class DeployFilesTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        with open(os.path.join(ARGS.repo, "docker", "compose.yaml")) as f:
            cls.compose = yaml.safe_load(f)
        with open(os.path.join(ARGS.repo, "scripts", "fleet.sh")) as f:
            cls.fleet = f.read()
        with open(os.path.join(ARGS.repo, "docker", "Dockerfile")) as f:
            dockerfile = f.read()
        runtime = dockerfile[dockerfile.index("AS runtime"):]
        entry = re.search(r'ENTRYPOINT (\[.*?\])\s*$', runtime.replace("\\\n", ""), re.M)
        cls.entrypoint = json.loads(entry.group(1))
        cls.services = cls.compose["services"]
        cls.replicas = sorted(n for n in cls.services if n.startswith("replica-"))
        cls.xinsd_help = subprocess.run([ARGS.xinsd, "--help"], capture_output=True, text=True,
                                        timeout=30).stdout

    def argv(self, service):
        """The xinsd command line of a compose service (the image's entrypoint + command)."""
        return self.entrypoint + list(self.services[service]["command"])

    def test_the_parts_are_fleet_shs(self):
        self.assertEqual(set(self.services), {"redis", "admin", "balancer"} | set(self.replicas))
        self.assertGreaterEqual(len(self.replicas), 2)
        self.assertEqual(self.replicas, [f"replica-{i}" for i in range(len(self.replicas))])
        for part in ("redis", "admin", "replica", "balancer"):
            self.assertIn(f'\\"part\\":\\"{part}\\"', self.fleet)  # its JSON lines

    def test_every_xinsd_has_fleet_shs_flags_and_xinsd_knows_them(self):
        common = flags(function_body(self.fleet, "start_xinsd"))
        replica = flags(function_body(self.fleet, "replica_flags"))
        self.assertIn("--checkpoint-key-file", common)
        self.assertIn("--map-source", replica)
        for service in ["admin"] + self.replicas:
            argv = self.argv(service)
            have = flags(" ".join(argv))
            want = common | (replica if service != "admin" else set())
            self.assertEqual(have, want, service)
            for flag in have:
                self.assertIn(flag, self.xinsd_help, f"{service}: xinsd has no {flag}")
            self.assertEqual(flag_value(argv, "--redis"), "redis:6379")
            for f in ("--redis-password-file", "--checkpoint-key-file", "--admin-token-file"):
                path = flag_value(argv, f)
                self.assertTrue(path.startswith("/run/secrets/"), (service, f, path))
                self.assertIn(path.rsplit("/", 1)[1], self.services[service]["secrets"])

    def test_replicas_copy_the_admins_maps_and_trust_only_the_network(self):
        admin_port = flag_value(self.argv("admin"), "--grpc-listen").rsplit(":", 1)[1]
        subnet = ipaddress.ip_network(
            self.compose["networks"]["xins"]["ipam"]["config"][0]["subnet"])
        for r in self.replicas:
            argv = self.argv(r)
            self.assertEqual(flag_value(argv, "--map-source"), f"admin:{admin_port}")
            self.assertTrue(ipaddress.ip_network(flag_value(argv, "--trusted-proxy"))
                            .subnet_of(subnet))
            self.assertNotIn("ports", self.services[r])  # reached through the balancer only

    def test_the_balancer_fronts_every_replica_on_its_ports(self):
        argv = self.argv(self.replicas[0])
        grpc_port = flag_value(argv, "--grpc-listen").rsplit(":", 1)[1]
        http_port = flag_value(argv, "--http-listen").rsplit(":", 1)[1]
        command = self.services["balancer"]["command"]
        self.assertEqual(sorted(command[2:]),
                         [f"{r}:{grpc_port},{r}:{http_port}" for r in self.replicas])
        published = {p.rsplit(":", 1)[1] for p in self.services["balancer"]["ports"]}
        self.assertEqual(published, {command[0].rsplit(":", 1)[1], command[1].rsplit(":", 1)[1]})

    def test_redis_is_private_and_needs_its_password(self):
        redis = self.services["redis"]
        self.assertNotIn("ports", redis)
        self.assertIn("--requirepass", " ".join(redis["command"]))
        self.assertIn("/run/secrets/xins_redis_password", " ".join(redis["command"]))
        for name, secret in self.compose["secrets"].items():
            self.assertTrue(secret["file"].startswith("./secrets/"), name)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--xinsd", required=True)
    parser.add_argument("--repo", required=True)
    ARGS, rest = parser.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
