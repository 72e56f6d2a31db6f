#!/usr/bin/env python3
"""The code's shape (issue 17, ../shared/conventions.md): no C++ source file outside tests/
over 600 lines, no function over 120 lines, and a comment at the top of every file saying what
it is for. Functions are found by brace matching after comments and string literals are
blanked (a body opens with `{` after a `)`, outside any other function); lambdas count toward
the function around them.
Usage: tests/style/code_shape.py [REPO]   Exit status 1 with one line per violation."""
import os
import re,sys,subprocess
repo=sys.argv[1] if len(sys.argv)>1 else os.path.join(os.path.dirname(os.path.abspath(__file__)),'..','..')
os.chdir(repo)
def sources():
    try:
        return subprocess.check_output(['git', 'ls-files', '*.cpp', '*.hpp', '*.h'],
                                       stderr=subprocess.DEVNULL).decode().split()
    except (OSError, subprocess.CalledProcessError):  # no git, or not a checkout
        out = []
        for top in ('engine', 'orchestrator', 'api', 'db'):
            for d, _, names in os.walk(top):
                out += [os.path.join(d, n) for n in names if n.endswith(('.cpp', '.hpp', '.h'))]
        return sorted(out)
files=[f for f in sources() if not f.startswith('tests/') and os.path.isfile(f)]
def strip(s):
    s=re.sub(r'//[^\n]*','',s)
    s=re.sub(r'/\*.*?\*/',lambda m:'\n'*m.group().count('\n'),s,flags=re.S)
    s=re.sub(r'R"(\w*)\((.*?)\)\1"',lambda m:'""'+'\n'*m.group().count('\n'),s,flags=re.S)
    s=re.sub(r'"(\\.|[^"\\\n])*"','""',s)
    s=re.sub(r"'(\\.|[^'\\\n])*'","''",s)
    return s
bad=0
for f in files:
    raw=open(f,errors='replace').read()
    n=raw.count('\n')
    if n>600: print(f'FILE {f}: {n} lines (at most 600)'); bad+=1
    first=[l for l in raw.split('\n') if l.strip() and not l.startswith('#pragma once')][:1]
    if not first or not first[0].lstrip().startswith('//'):
        print(f'TOP {f}: no comment at the top saying what the file is for'); bad+=1
    s=strip(raw)
    stack=[]  # (kind,start_line)
    line=1; i=0; prev=''
    for i,c in enumerate(s):
        if c=='\n': line+=1
        elif c=='{':
            head=s[max(0,i-300):i]
            h=head.rstrip()
            kind='block'
            if not any(k=='func' for k,_,_ in stack):
                last=re.split(r'[;{}]',head)[-1]
                if re.search(r'\b(namespace|class|struct|enum|union)\b[^()]*$',last) or re.search(r'extern\s+""\s*$',last): kind='scope'
                elif re.search(r'\)\s*(const|noexcept|override|final|mutable|->\s*[\w:<>,\s\*&]+|\s)*$',last) or re.search(r'\)\s*:\s*[\s\S]*\)\s*$',last): kind='func'
            stack.append((kind,line,f))
        elif c=='}':
            if stack:
                k,l0,_=stack.pop()
                if k=='func' and line-l0+1>120: print(f'FUNC {f}:{l0}: {line-l0+1} lines (at most 120)'); bad+=1
print('code shape:', bad, 'violations in', len(files), 'files')
sys.exit(1 if bad else 0)
